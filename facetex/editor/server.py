"""``facetex edit``: check and correct delineations in the browser, on the researcher's own files.

A small local web server (the standard library's, bound to 127.0.0.1 only)
serves a page (``facetex/editor/static/``: all JavaScript and CSS ship with facetex,
nothing comes from the network) and a JSON API:

=========================  =================================================
``GET /``                  the editor page
``GET /api/faces``         the faces: id, name, size, fit-quality flags
``GET /api/face/ID``       one face: points ``(x, y)`` px, lines, mirror pairs
``GET /image/ID``          the image's bytes
``GET /thumb/ID``          a 96 px high JPEG for the list
``POST /api/save/ID``      ``{"points": [[x, y], ...]}``: write the ``.tem``
``POST /api/refit/ID``     ``{"points": ..., "fixed": [i, ...]}``: the shape
                           model fitted to the fixed points; the others moved
=========================  =================================================

Security: every request needs the random token printed with the URL
(``?token=`` or an ``X-Facetex-Token`` header), else 403. Faces are named
by their index in the list given at start-up, never by a path, so nothing
outside those files can be read or written; a face whose image or template
resolves (through a symbolic link) outside the folders given is refused at
start-up, and again at every save. A bad request gets a 4xx with a one-line
message and changes nothing.

Saving writes the ``.tem`` atomically, keeping every byte but the moved
points' rows (:func:`facetex.io.tem.format_tem`), and keeps the previous
version as ``NAME.tem~``.
"""

from __future__ import annotations

import json
import mimetypes
import re
import secrets
import threading
from dataclasses import dataclass
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import numpy as np

from facetex.core.errors import FacetexError
from facetex.io.tem import format_tem, read_tem
from facetex.io.names import tem_path_for

STATIC = Path(__file__).resolve().parent / "static"
MAX_BODY = 2_000_000


@dataclass
class EditFace:
    image: Path
    tem: Path
    root: Path
    flag: float | None = None
    saved: int = 0
    point_scores: list[float] | None = None  # delineate's per-point uncertainty (inter-pupil distances)


#: The names this server answers to (with its port): it listens on 127.0.0.1 only.
LOOPBACK_NAMES = ("127.0.0.1", "localhost")


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
        return True
    except ValueError:
        return False


def collect_faces(inputs, warn=None) -> list[EditFace]:
    """The delineated images named by ``inputs`` (files or folders), each inside the folder it came from."""
    from facetex.io.faces import folder_images

    warn = warn or (lambda m: None)
    faces, seen = [], set()
    for given in map(Path, inputs):
        if given.is_dir():
            root, candidates = given, folder_images(given)
        elif given.exists():
            root, candidates = given.parent, [given]
        else:
            raise FacetexError("not found", given)
        flags = _flags(root)
        for img in candidates:
            tem = tem_path_for(img)
            if not tem.exists():
                continue
            if not (_inside(img, root) and _inside(tem, root)):
                warn(f"refused {img}: it or its template links outside {root}")
                continue
            key = str(img.resolve())
            if key not in seen:
                seen.add(key)
                flag, scores = flags.get(img.name, (None, None))
                if scores is not None and tem.stat().st_mtime > (root / "delineation.csv").stat().st_mtime + 1:
                    scores = None  # the template was edited since delineate scored its points
                faces.append(EditFace(img, tem, root, flag, point_scores=scores))
    if not faces:
        raise FacetexError("no delineated images to edit (each needs its .tem beside it)")
    return faces


def _flags(root: Path) -> dict[str, tuple[float | None, list[float] | None]]:
    """What ``delineate`` wrote of each image's fit (``delineation.csv``): its expected error and every
    point's score, when there (a damaged table counts as none)."""
    import csv
    import math

    p = root / "delineation.csv"
    if not p.exists():
        return {}
    out = {}
    try:
        with open(p, newline="") as fh:
            for r in csv.DictReader(fh):
                if not r.get("image"):
                    continue
                e = float(r["expected_nme"]) if r.get("expected_nme") else None
                scores = [float(v) for v in r["point_scores"].split(";")] if r.get("point_scores") else None
                if scores is not None and not all(math.isfinite(v) for v in scores):
                    scores = None
                out[r["image"]] = (e, scores)
    except (OSError, ValueError, KeyError):
        return {}
    return out


class EditorServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, faces: list[EditFace], token: str, port: int = 0, layout=None):
        self.faces, self.token, self.layout = faces, token, layout
        self.lock = threading.Lock()
        self.thumbs: dict[int, bytes] = {}
        super().__init__(("127.0.0.1", port), Handler)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}/?token={self.token}"


class _Bad(Exception):
    def __init__(self, status: HTTPStatus, message: str):
        super().__init__(message)
        self.status = status


class Handler(BaseHTTPRequestHandler):
    server: EditorServer
    protocol_version = "HTTP/1.1"

    def log_message(self, *args):  # quiet: the terminal shows the URL, not every request
        pass

    # ---------------------------------------------------------------- plumbing
    def _send(self, status: HTTPStatus, body: bytes, ctype: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, obj, status=HTTPStatus.OK) -> None:
        self._send(status, json.dumps(obj).encode(), "application/json")

    def _error(self, status: HTTPStatus, message: str) -> None:
        self._json({"error": message}, status)

    def _authorised(self, query: dict) -> bool:
        given = self.headers.get("X-Facetex-Token") or (query.get("token") or [""])[0]
        return secrets.compare_digest(given.encode(), self.server.token.encode())

    def _face(self, text: str) -> tuple[int, EditFace]:
        if not re.fullmatch(r"\d{1,6}", text or ""):
            raise _Bad(HTTPStatus.NOT_FOUND, "no such face")
        k = int(text)
        if not 0 <= k < len(self.server.faces):
            raise _Bad(HTTPStatus.NOT_FOUND, "no such face")
        face = self.server.faces[k]
        for p in (face.image, face.tem):  # a link swapped in since start-up is refused too
            if not _inside(p, face.root):
                raise _Bad(HTTPStatus.FORBIDDEN, "file links outside the folder given")
        return k, face

    def _local_origin(self) -> bool:
        """The request names this server as its host, and comes (if it says) from a page of this server: a page
        elsewhere that learned the token (a DNS-rebinding attack) is refused."""
        port = self.server.server_address[1]
        allowed = {f"{h}:{port}" for h in LOOPBACK_NAMES}
        host = (self.headers.get("Host") or "").strip().lower()
        if host not in allowed:
            return False
        origin = self.headers.get("Origin")
        if origin is not None and origin.strip().lower() not in {f"http://{a}" for a in allowed}:
            return False
        return True

    def _route(self):
        url = urlparse(self.path)
        if ".." in url.path or "//" in url.path or "\\" in url.path:
            raise _Bad(HTTPStatus.BAD_REQUEST, "bad path")
        if not self._local_origin():
            raise _Bad(HTTPStatus.FORBIDDEN, "this editor answers its own address only")
        if not self._authorised(parse_qs(url.query)):
            raise _Bad(HTTPStatus.FORBIDDEN, "missing or wrong token")
        parts = [p for p in url.path.split("/") if p]
        return parts

    def do_GET(self):  # noqa: N802 (the standard library's name)
        try:
            parts = self._route()
            if not parts:  # the page, its asset links carrying the token (every request needs it)
                page = (STATIC / "editor.html").read_text(encoding="utf-8")
                for asset in ("editor.js", "editor.css"):
                    page = page.replace(f"static/{asset}", f"static/{asset}?token={self.server.token}")
                return self._send(HTTPStatus.OK, page.encode("utf-8"), "text/html; charset=utf-8")
            if parts[0] == "static" and len(parts) == 2 and parts[1] in ("editor.js", "editor.css"):
                ctype = "text/javascript" if parts[1].endswith(".js") else "text/css"
                return self._send(HTTPStatus.OK, (STATIC / parts[1]).read_bytes(), ctype + "; charset=utf-8")
            if parts == ["api", "faces"]:
                return self._json([{"id": k, "name": f.image.name, "flag": f.flag, "saved": f.saved}
                                   for k, f in enumerate(self.server.faces)])
            if len(parts) == 3 and parts[:2] == ["api", "face"]:
                return self._json(self._describe(*self._face(parts[2])))
            if len(parts) == 2 and parts[0] == "thumb":
                k, face = self._face(parts[1])
                return self._send(HTTPStatus.OK, self._thumb(k, face), "image/jpeg")
            if len(parts) == 2 and parts[0] == "image":
                _, face = self._face(parts[1])
                ctype = mimetypes.guess_type(face.image.name)[0] or "application/octet-stream"
                return self._send(HTTPStatus.OK, face.image.read_bytes(), ctype)
            raise _Bad(HTTPStatus.NOT_FOUND, "not found")
        except _Bad as exc:
            self._error(exc.status, str(exc))
        except (FacetexError, OSError) as exc:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, str(exc))

    def do_POST(self):  # noqa: N802
        try:
            parts = self._route()
            if len(parts) != 3 or parts[0] != "api" or parts[1] not in ("save", "refit"):
                raise _Bad(HTTPStatus.NOT_FOUND, "not found")
            k, face = self._face(parts[2])
            body = self._body()
            template = read_tem(face.tem)
            points = _points(body.get("points"), template.n_points)
            if parts[1] == "save":
                self._save(face, template, points)
                return self._json({"ok": True, "saved": face.saved})
            fixed = body.get("fixed", [])
            if not isinstance(fixed, list) or not all(isinstance(i, int) and 0 <= i < template.n_points
                                                      for i in fixed):
                raise _Bad(HTTPStatus.BAD_REQUEST, "fixed must be a list of point indices")
            return self._json({"points": refit(points, sorted(set(fixed)), self._layout(template)).tolist()})
        except _Bad as exc:
            self._error(exc.status, str(exc))
        except FacetexError as exc:
            self._error(HTTPStatus.UNPROCESSABLE_ENTITY, str(exc))
        except OSError as exc:
            self._error(HTTPStatus.INTERNAL_SERVER_ERROR, f"cannot write ({exc.strerror})")

    # ---------------------------------------------------------------- the work
    def _body(self) -> dict:
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            raise _Bad(HTTPStatus.BAD_REQUEST, "bad Content-Length") from None
        if not 0 < n <= MAX_BODY:
            raise _Bad(HTTPStatus.BAD_REQUEST, "the body must be JSON of at most 2 MB")
        try:
            body = json.loads(self.rfile.read(n))
        except (ValueError, UnicodeDecodeError):
            raise _Bad(HTTPStatus.BAD_REQUEST, "the body is not JSON") from None
        if not isinstance(body, dict):
            raise _Bad(HTTPStatus.BAD_REQUEST, "the body must be a JSON object")
        return body

    def _thumb(self, k: int, face: EditFace) -> bytes:
        """A 96 px high JPEG of the face for the list (made once)."""
        import cv2

        from facetex.io.images import encode_image, read_image

        cache = self.server.thumbs
        if k not in cache:
            img = read_image(face.image)
            h, w = img.shape[:2]
            small = cv2.resize(img, (max(1, round(w * 96 / h)), 96), interpolation=cv2.INTER_AREA)
            cache[k] = encode_image(small, ".jpg")
        return cache[k]

    def _layout(self, template):
        from facetex.types.layout import layout_for, load_layout

        return load_layout(self.server.layout) if self.server.layout else layout_for(template.n_points)

    def _describe(self, k: int, face: EditFace) -> dict:
        from facetex.io.faces import image_size

        template = read_tem(face.tem)
        layout = self._layout(template)
        h, w = image_size(face.image)
        pairs = layout.mirror_permutation().tolist() if layout is not None and layout.n_points == \
            template.n_points else list(range(template.n_points))
        regions = {}
        if layout is not None and layout.n_points == template.n_points:
            for name, idx in layout.regions.items():
                for i in idx:
                    regions.setdefault(int(i), name)
        return {"id": k, "name": face.image.name, "width": w, "height": h, "points": template.points.tolist(),
                "lines": [list(ln.indices) for ln in template.lines], "mirror": pairs,
                "regions": {str(i): r for i, r in regions.items()}, "layout": layout.name if layout else None,
                "flag": face.flag,
                # the points delineate was least sure of; none once the template no longer has its points
                "point_scores": face.point_scores if face.point_scores is not None and face.saved == 0
                and len(face.point_scores) == template.n_points else None}

    def _save(self, face: EditFace, template, points: np.ndarray) -> None:
        from facetex.core.files import atomic_write_bytes
        from facetex.io.faces import image_size
        from facetex.types.face import check_points

        new = template.with_points(points)
        try:  # what every reader of the template will accept, checked before anything is written
            check_points(new, image_size(face.image), face.tem)
        except FacetexError as exc:
            raise _Bad(HTTPStatus.UNPROCESSABLE_ENTITY, exc.reason) from None
        with self.server.lock:
            text = format_tem(new)
            backup = face.tem.with_name(face.tem.name + "~")
            # the previous version, written as a new file in place (a link planted as NAME.tem~ is replaced,
            # never written through)
            atomic_write_bytes(backup, face.tem.read_bytes())
            atomic_write_bytes(face.tem, text.encode("utf-8"))
            face.saved += 1


def _points(value, n: int) -> np.ndarray:
    """The posted points, checked: ``n`` finite ``[x, y]`` pairs within a sane range."""
    if not isinstance(value, list) or len(value) != n:
        raise _Bad(HTTPStatus.BAD_REQUEST, f"points must be a list of {n} [x, y] pairs")
    try:
        pts = np.array([[float(p[0]), float(p[1])] for p in value], dtype=np.float64)
    except (TypeError, ValueError, IndexError, KeyError):
        raise _Bad(HTTPStatus.BAD_REQUEST, f"points must be a list of {n} [x, y] pairs") from None
    if not np.isfinite(pts).all() or np.abs(pts).max() > 1e6:
        raise _Bad(HTTPStatus.BAD_REQUEST, "points must be finite pixel coordinates")
    return pts


def refit(points: np.ndarray, fixed: list[int], layout) -> np.ndarray:
    """The shape model fitted to the ``fixed`` points; they stay exactly where they are, the others move.

    Uses the point distribution model of the shipped ASM (its layout must
    match); with fewer than 3 fixed points the pose comes from all points.
    """
    import asm

    from facetex.geometry import alignment

    model = asm.load_model()
    pts = np.asarray(points, dtype=np.float64)
    if layout is None or model.layout.n_points != len(pts):
        raise FacetexError(f"re-fitting needs a shape model for {len(pts)} points; the shipped one has "
                           f"{model.layout.n_points}")
    w = np.full(len(pts), 1e-3)  # the unmoved points only steady the fit
    w[fixed] = 1.0
    shape = model.shape
    b = np.zeros(shape.n_modes)
    w2 = np.repeat(w, 2)
    ridge = np.diag(1e-3 / np.maximum(shape.variances, 1e-12))
    pose = alignment.similarity_fit(shape.shape(b), pts, w)
    for _ in range(20):  # weighted Cootes iteration: shape parameters in model units, then the pose
        y = alignment.apply(alignment.invert(pose), pts)
        aw = shape.modes * w2[None, :]
        b = shape.constrain(np.linalg.solve(aw @ shape.modes.T + ridge, aw @ (y - shape.mean).ravel()))
        pose = alignment.similarity_fit(shape.shape(b), pts, w)
    out = alignment.apply(pose, shape.shape(b))
    out[fixed] = pts[fixed]
    return out


def serve(inputs, *, layout=None, port: int = 0, open_browser: bool = True, warn=None) -> EditorServer:
    """Start the editor on ``inputs`` (files or folders); returns the running server (``.url``)."""
    faces = collect_faces(inputs, warn)
    token = secrets.token_urlsafe(18)
    try:
        server = EditorServer(faces, token, port, layout)
    except OSError as exc:
        raise FacetexError(f"cannot listen on 127.0.0.1:{port} ({exc.strerror})") from None
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    if open_browser:
        import webbrowser

        webbrowser.open(server.url)
    return server
