"""Command line: `webcam3d record|offset|export|report ...` (see `webcam3d -h`).

Bad input ends with one line `webcam3d: error: <file or URL>: <problem>` and exit status 2,
never a traceback. `record` exits 0 when its recording is ok, 130 when it was interrupted
(frames kept) and 1 when it failed (no frame received).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path


def _record(args: argparse.Namespace) -> int:
    from webcam3d.app.record import RecordConf, record
    from webcam3d.app.stream_url import read_credentials, with_credentials

    creds = read_credentials(args.credentials_env, args.credentials_file, os.environ)
    url = args.url if creds is None else with_credentials(args.url, creds)
    conf = RecordConf(
        duration_s=args.duration,
        segment_s=args.segment,
        fps=args.fps,
        reconnect_wait_s=args.reconnect_wait,
        read_timeout_s=args.timeout,
        open_timeout_s=args.timeout,
        jpeg_quality=args.jpeg_quality,
    )
    out = record(url, args.out, conf)
    from webcam3d.io import read_json

    meta = read_json(out / "recording.json")
    print(f"{out}: {meta['frames']} frames, {len(meta['segments'])} segments, {meta['reconnects']} reconnects, "
          f"status {meta['status']}{' (' + meta['reason'] + ')' if meta['reason'] else ''}")
    return {"ok": 0, "interrupted": 130}.get(meta["status"], 1)


def _offset(args: argparse.Namespace) -> int:
    from webcam3d.app.record import initial_offset, time_model

    ref = args.recordings[0]
    print("recording\toffset_s\tframe_interval_s")
    for rec in args.recordings:
        alpha, _ = time_model(rec)
        print(f"{rec}\t{initial_offset(ref, rec):.3f}\t{alpha:.5f}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from webcam3d.app.export import export

    for path in export(args.recon_dir, args.out_dir, frustum_size=args.frustum_size):
        print(path)
    return 0


def _report(args: argparse.Namespace) -> int:
    from webcam3d.report.pages import dataset_report

    print(dataset_report(args.dataset_dir, args.out, name=args.name))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="webcam3d", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("record", help="record a stream URL into MJPEG segments with per-frame wall-clock times")
    r.add_argument("url", help="http(s)://, rtsp:// or file:// URL that OpenCV/FFmpeg can open")
    r.add_argument("--duration", type=float, required=True, help="seconds to record")
    r.add_argument("--out", type=Path, required=True, help="new recording directory")
    r.add_argument("--segment", type=float, default=300.0, help="segment length in seconds (default 300)")
    r.add_argument("--fps", type=float, default=None, help="nominal fps, stored in recording.json (default: stream's)")
    r.add_argument("--reconnect-wait", type=float, default=1.0, help="seconds between reconnect attempts")
    r.add_argument("--timeout", type=float, default=10.0, help="open/read timeout in seconds")
    r.add_argument("--jpeg-quality", type=int, default=90, help="JPEG quality 1-100 of the stored frames (default 90)")
    r.add_argument("--credentials-env", metavar="NAME", default=None,
                   help="environment variable holding user:password for the URL")
    r.add_argument("--credentials-file", metavar="PATH", type=Path, default=None,
                   help="file whose first line is user:password for the URL")
    r.set_defaults(func=_record)

    o = sub.add_parser("offset", help="initial time offsets of recordings started together (first is reference)")
    o.add_argument("recordings", type=Path, nargs="+")
    o.set_defaults(func=_offset)

    e = sub.add_parser("export", help="export a reconstruction directory to PLY/CSV/Parquet")
    e.add_argument("recon_dir", type=Path)
    e.add_argument("out_dir", type=Path)
    e.add_argument("--frustum-size", type=float, default=None, help="frustum depth in scene units (default: auto)")
    e.set_defaults(func=_export)

    h = sub.add_parser("report", help="write a self-contained HTML report of one results/<dataset> directory")
    h.add_argument("dataset_dir", type=Path)
    h.add_argument("out", type=Path)
    h.add_argument("--name", default=None)
    h.set_defaults(func=_report)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    from webcam3d.io import InputError

    try:
        return args.func(args)
    except (InputError, OSError, ValueError) as exc:
        print(f"webcam3d: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("webcam3d: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
