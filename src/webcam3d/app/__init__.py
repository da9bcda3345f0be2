"""Application layer: the `webcam3d` command line (cli), the stream recorder (record, with
stream_url for URLs and credentials) and the exports of a reconstruction (export)."""
