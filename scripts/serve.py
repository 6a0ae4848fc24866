#!/usr/bin/env python3
"""Static server for the demo: like `python3 -m http.server`, bound to 127.0.0.1, but it sends
gzip-compressed bodies to clients that accept them (as any production host would), so the page
loads in about half the bytes (the wasm module compresses from ~5 MB to ~1.2 MB).

Usage: serve.py PORT DIRECTORY
"""
import gzip
import http.server
import os
import sys
import threading

COMPRESSIBLE = {".wasm", ".js", ".mjs", ".css", ".html", ".json", ".svg", ".safetensors", ".ts", ".md"}
_cache = {}
_lock = threading.Lock()


class Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".wasm": "application/wasm", ".mjs": "text/javascript"}

    def send_head(self):
        path = self.translate_path(self.path)
        ext = os.path.splitext(path)[1]
        accepts = "gzip" in self.headers.get("Accept-Encoding", "")
        if not accepts or ext not in COMPRESSIBLE or not os.path.isfile(path):
            return super().send_head()
        st = os.stat(path)
        key = (path, st.st_mtime_ns, st.st_size)
        with _lock:
            body = _cache.get(key)
        if body is None:
            with open(path, "rb") as f:
                body = gzip.compress(f.read(), compresslevel=6)
            with _lock:
                _cache[key] = body
        self.send_response(200)
        self.send_header("Content-Type", self.guess_type(path))
        self.send_header("Content-Encoding", "gzip")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Vary", "Accept-Encoding")
        self.send_header("Last-Modified", self.date_time_string(int(st.st_mtime)))
        self.end_headers()
        from io import BytesIO

        return BytesIO(body)


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: serve.py PORT DIRECTORY")
    port, directory = int(sys.argv[1]), sys.argv[2]
    handler = lambda *a, **k: Handler(*a, directory=directory, **k)  # noqa: E731
    with http.server.ThreadingHTTPServer(("127.0.0.1", port), handler) as httpd:
        print(f"serving {directory} at http://127.0.0.1:{port}/ (gzip)", flush=True)
        httpd.serve_forever()


if __name__ == "__main__":
    main()
