# The nine default datasets: synthetic twins of the paper's Table 1 (Wu, Schindler, Albl),
# generated with exact ground truth by `webcam3d.synth` (rules/synth.smk).
datasets:
  croatia: {twin: croatia}
  newyork: {twin: newyork}
  timesq: {twin: timesq}
  aalshav: {twin: aalshav}
  branhot: {twin: branhot}
  branpor: {twin: branpor}
  rottpor: {twin: rottpor}
  texair: {twin: texair}
  lauwhav: {twin: lauwhav}
