"""A local MJPEG-over-HTTP server for recorder tests: multipart/x-mixed-replace JPEG frames,
each carrying its frame number as 16 black/white blocks (survives JPEG and mp4v)."""

from __future__ import annotations

import itertools
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

W, H, BITS, BLOCK = 192, 96, 16, 12


def encode_number(n: int) -> np.ndarray:
    img = np.full((H, W, 3), 90, np.uint8)
    for b in range(BITS):
        v = 255 if (n >> b) & 1 else 0
        y0, x0 = 10 + (b // 8) * (BLOCK + 8), 10 + (b % 8) * (BLOCK + 10)
        img[y0 : y0 + BLOCK, x0 : x0 + BLOCK] = v
    cv2.putText(img, str(n), (10, H - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1)
    return img


def decode_number(img: np.ndarray) -> int:
    gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    n = 0
    for b in range(BITS):
        y0, x0 = 10 + (b // 8) * (BLOCK + 8), 10 + (b % 8) * (BLOCK + 10)
        if gray[y0 + 3 : y0 + BLOCK - 3, x0 + 3 : x0 + BLOCK - 3].mean() > 128:
            n |= 1 << b
    return n


class MJPEGServer:
    """Serves numbered frames at `fps` on 127.0.0.1:`port` (0 = any free port). The frame
    counter is shared across restarts, so numbers keep increasing; `sent` lists every frame
    number written to a client socket."""

    def __init__(self, fps: float = 20.0, port: int = 0):
        self.fps = fps
        self.port = port
        self.counter = itertools.count()
        self.sent: list[int] = []
        self._stop = threading.Event()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def start(self) -> "MJPEGServer":
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # quiet
                pass

            def do_GET(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-cache")
                self.end_headers()
                t0 = time.monotonic()
                for k in itertools.count():
                    if server._stop.is_set() or k > 100000:
                        break
                    n = next(server.counter)
                    ok, jpg = cv2.imencode(".jpg", encode_number(n), [cv2.IMWRITE_JPEG_QUALITY, 90])
                    data = jpg.tobytes()
                    try:
                        self.wfile.write(
                            b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                            + str(len(data)).encode()
                            + b"\r\n\r\n"
                            + data
                            + b"\r\n"
                        )
                        self.wfile.flush()
                    except (BrokenPipeError, ConnectionResetError, OSError):
                        break
                    server.sent.append(n)
                    delay = t0 + (k + 1) / server.fps - time.monotonic()
                    if delay > 0:
                        server._stop.wait(delay)
                self.close_connection = True

        class Server(ThreadingHTTPServer):
            allow_reuse_address = True
            daemon_threads = True

        self._stop.clear()
        self._httpd = Server(("127.0.0.1", self.port), Handler)
        self.port = self._httpd.server_address[1]
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and drop every open connection (what a camera reboot looks like)."""
        self._stop.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
