"""Image helpers for artifact previews (RGB uint8 in, RGB uint8 out): depth and residual maps with their colour
bars, masks and object outlines over camera images, point clouds rendered with depth shading, axes and a scale
bar, paths in two orthographic views, and the legend strip every coloured preview carries.

A reader judges a preview in a second: every colour in it is named in a legend strip (drawn with
``cv2.putText``, no plotting library), every 3-D view says which way the world axes point and how long 10 cm is.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["depth_preview", "depth_with_bar", "colour_bar", "mask_overlay", "mask_outline", "legend_strip",
           "with_legend", "caption", "stack_h", "stack_v", "fit", "project_points", "hull_outline",
           "scatter_render", "path_views", "histogram", "GREY", "RED", "ORANGE", "BLUE", "GREEN", "PURPLE", "AMBER"]

GREY, RED, ORANGE, BLUE = (150, 150, 150), (220, 40, 40), (255, 150, 0), (40, 90, 255)
GREEN, PURPLE, AMBER = (40, 200, 40), (150, 60, 200), (255, 200, 0)
_FONT, _SCALE, _LINE = 0, 0.42, 14  # cv2.FONT_HERSHEY_SIMPLEX; text height ~10 px at this scale
_INK, _PAPER = (20, 20, 20), (250, 250, 250)

Layer = tuple  # (P (N, 3) metres, RGB colour) or (P, colour, label)


def _cv2():
    import cv2

    return cv2


def _text(img: np.ndarray, s: str, org: tuple[int, int], colour=_INK, scale: float = _SCALE) -> None:
    _cv2().putText(img, s, (int(org[0]), int(org[1])), _FONT, scale, colour, 1, 16)  # 16: cv2.LINE_AA


def _text_w(s: str, scale: float = _SCALE) -> int:
    return _cv2().getTextSize(s, _FONT, scale, 1)[0][0]


def legend_strip(width: int, items: Sequence[tuple[str, tuple[int, int, int]]], title: str = "") -> np.ndarray:
    """A strip (h, ``width``, 3) uint8 naming each colour: a filled swatch then its label, wrapped over lines."""
    rows: list[list[tuple[str, tuple]]] = [[]]
    x = 6 + (_text_w(title) + 10 if title else 0)
    for label, colour in items:
        w = 16 + _text_w(label) + 12
        if rows[-1] and x + w > width - 4:
            rows.append([])
            x = 6
        rows[-1].append((label, colour))
        x += w
    img = np.full((_LINE * len(rows) + 6, width, 3), _PAPER, np.uint8)
    y = 3
    for i, row in enumerate(rows):
        x = 6
        if i == 0 and title:
            _text(img, title, (x, y + 11))
            x += _text_w(title) + 10
        for label, colour in row:
            img[y + 2:y + 12, x:x + 10] = colour
            _text(img, label, (x + 14, y + 11))
            x += 16 + _text_w(label) + 12
        y += _LINE
    return img


def caption(width: int, text: str) -> np.ndarray:
    """A strip (h, ``width``, 3) uint8 holding ``text``, wrapped at spaces to the width."""
    lines, cur = [], ""
    for word in text.split():
        if cur and _text_w(cur + " " + word) > width - 10:
            lines.append(cur)
            cur = word
        else:
            cur = f"{cur} {word}".strip()
    lines.append(cur)
    img = np.full((_LINE * len(lines) + 6, width, 3), _PAPER, np.uint8)
    for i, s in enumerate(lines):
        _text(img, s, (5, 3 + _LINE * i + 11))
    return img


def stack_v(*imgs: np.ndarray) -> np.ndarray:
    """Images one above the other, each padded on the right with white to the widest."""
    w = max(i.shape[1] for i in imgs)
    return np.concatenate([np.pad(i, ((0, 0), (0, w - i.shape[1]), (0, 0)), constant_values=255) for i in imgs])


def stack_h(*imgs: np.ndarray, gap: int = 4) -> np.ndarray:
    """Images side by side, each padded below with white to the tallest, ``gap`` white pixels between."""
    h = max(i.shape[0] for i in imgs)
    out = []
    for k, i in enumerate(imgs):
        out.append(np.pad(i, ((0, h - i.shape[0]), (0, 0), (0, 0)), constant_values=255))
        if k < len(imgs) - 1 and gap:
            out.append(np.full((h, gap, 3), 255, np.uint8))
    return np.concatenate(out, axis=1)


def with_legend(img: np.ndarray, items: Sequence[tuple[str, tuple[int, int, int]]], title: str = "") -> np.ndarray:
    """``img`` with a legend strip below it."""
    return stack_v(img, legend_strip(img.shape[1], items, title))


def fit(img: np.ndarray, max_w: int, max_h: int | None = None) -> np.ndarray:
    """Downscale ``img`` (never up) to fit ``max_w`` x ``max_h`` pixels, aspect kept."""
    h, w = img.shape[:2]
    f = min(max_w / w, (max_h or h) / h)
    if f >= 1:
        return img
    return _cv2().resize(img, (max(1, int(w * f)), max(1, int(h * f))), interpolation=3)  # 3: cv2.INTER_AREA


def _depth_range(d: np.ndarray) -> tuple[np.ndarray, float, float]:
    valid = np.isfinite(d) & (d > 0)
    if not valid.any():
        return valid, 0.0, 1.0
    lo, hi = np.percentile(d[valid], [1, 99])
    return valid, float(lo), float(max(hi, lo + 1e-6))


def depth_preview(depth: np.ndarray) -> np.ndarray:
    """Colour-map a depth image (H, W) metres to RGB (H, W, 3) uint8 (TURBO: near red, far blue); invalid black."""
    cv2 = _cv2()
    d = np.asarray(depth, dtype=np.float64)
    valid, lo, hi = _depth_range(d)
    out = np.zeros(d.shape + (3,), np.uint8)
    if not valid.any():
        return out
    norm = np.clip((np.where(valid, d, lo) - lo) / (hi - lo), 0, 1)
    img = cv2.applyColorMap((255 * (1 - norm)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    out[valid] = img[valid]
    return out


def colour_bar(width: int, cmap: int, lo_label: str, hi_label: str, title: str = "",
               reverse: bool = False) -> np.ndarray:
    """A strip (h, ``width``, 3): the OpenCV colour map ``cmap`` across the width (its value 0 at the left, or
    at the right with ``reverse``), and below it ``lo_label`` at the left end, ``title`` mid-way, ``hi_label``
    at the right end."""
    cv2 = _cv2()
    img = np.full((32, width, 3), _PAPER, np.uint8)
    x0, x1 = 6, max(width - 6, 7)
    ramp = np.linspace(0, 255, x1 - x0).astype(np.uint8)
    ramp = ramp[::-1] if reverse else ramp
    img[3:13, x0:x1] = cv2.applyColorMap(ramp[None, :], cmap)[0, :, ::-1][None]
    _text(img, lo_label, (x0, 27))
    _text(img, hi_label, (x1 - _text_w(hi_label), 27))
    if title and _text_w(lo_label) + _text_w(title) + _text_w(hi_label) + 40 < width:
        _text(img, title, (width // 2 - _text_w(title) // 2, 27))
    return img


def depth_with_bar(depth: np.ndarray, title: str = "depth", unit: str | None = "m", max_side: int = 480) -> np.ndarray:
    """``depth_preview`` of ``depth`` (downscaled to ``max_side``) with its colour bar: the 1st and 99th
    percentiles in ``unit`` at its ends (just 'near' and 'far' for ``unit`` None: a relative depth)."""
    cv2 = _cv2()
    d = np.asarray(depth, np.float64)
    img = fit(depth_preview(d), max_side, max_side)
    valid, lo, hi = _depth_range(d)
    lo_s, hi_s = ("near", "far") if unit is None else (f"near {lo:.2f} {unit}", f"{hi:.2f} {unit} far")
    bar = colour_bar(img.shape[1], cv2.COLORMAP_TURBO, lo_s, f"{hi_s}  (black: none)", title, reverse=True)
    return stack_v(img, bar)


def mask_overlay(rgb: np.ndarray, mask: np.ndarray, colour=(0, 255, 0), alpha: float = 0.5) -> np.ndarray:
    """Blend ``colour`` over ``rgb`` (H, W, 3) where ``mask`` (H, W) is true."""
    out = np.asarray(rgb, dtype=np.float64).copy()
    m = np.asarray(mask, bool)
    out[m] = (1 - alpha) * out[m] + alpha * np.asarray(colour, dtype=np.float64)
    return out.clip(0, 255).astype(np.uint8)


def mask_outline(rgb: np.ndarray, mask: np.ndarray, colour=GREEN, thickness: int = 2,
                 fill_alpha: float = 0.25) -> np.ndarray:
    """``rgb`` (H, W, 3) with ``mask`` (H, W) lightly filled and its outline drawn in ``colour``."""
    cv2 = _cv2()
    out = np.ascontiguousarray(mask_overlay(rgb, mask, colour, fill_alpha) if fill_alpha > 0 else np.array(rgb))
    contours, _ = cv2.findContours(np.asarray(mask, np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(out, contours, -1, tuple(int(c) for c in colour), thickness, cv2.LINE_AA)
    return out


def project_points(P_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels (N, 2) (u right, v down) and depths (N,) metres of world points (N, 3) in an OpenCV camera."""
    P = np.asarray(P_world, np.float64).reshape(-1, 3)
    R, t = np.asarray(T_world_cam)[:3, :3], np.asarray(T_world_cam)[:3, 3]
    P_cam = (P - t) @ R  # inv(T_world_cam) applied to row vectors
    z = P_cam[:, 2]
    uv = (P_cam @ np.asarray(K, np.float64).T)[:, :2] / np.where(np.abs(z) < 1e-9, 1e-9, z)[:, None]
    return uv, z


def hull_outline(rgb: np.ndarray, P_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                 colour=ORANGE, thickness: int = 2, dashed: bool = False) -> np.ndarray:
    """``rgb`` with the outline of world points ``P_world`` (N, 3) as the camera (K, T_world_cam) sees them:
    the convex hull of their projections (the silhouette place_object fits), solid or dashed."""
    cv2 = _cv2()
    out = np.ascontiguousarray(np.array(rgb, np.uint8))
    uv, z = project_points(P_world, K, T_world_cam)
    uv = uv[z > 0.05]
    if len(uv) < 3:
        return out
    hull = cv2.convexHull(np.round(uv).astype(np.int32)).reshape(-1, 2)
    col = tuple(int(c) for c in colour)
    if not dashed:
        cv2.polylines(out, [hull.reshape(-1, 1, 2)], True, col, thickness, cv2.LINE_AA)
        return out
    for a, b in zip(hull, np.roll(hull, -1, axis=0)):
        n = max(1, int(np.linalg.norm(b - a) / 6))
        for k in range(0, n, 2):
            p = a + (b - a) * k / n
            q = a + (b - a) * min(k + 1, n) / n
            cv2.line(out, tuple(int(v) for v in p), tuple(int(v) for v in q), col, thickness, cv2.LINE_AA)
    return out


def points_over(rgb: np.ndarray, P_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, colour=GREEN,
                radius: int = 2) -> np.ndarray:
    """``rgb`` with world points ``P_world`` (N, 3) drawn as dots where the camera (K, T_world_cam) sees them."""
    cv2 = _cv2()
    out = np.ascontiguousarray(np.array(rgb, np.uint8))
    uv, z = project_points(P_world, K, T_world_cam)
    col = tuple(int(c) for c in colour)
    for u, v in np.round(uv[z > 0.05]).astype(int):
        cv2.circle(out, (int(u), int(v)), radius, col, -1, cv2.LINE_AA)
    return out


def plane_grid(rgb: np.ndarray, n: np.ndarray, h: float, centre: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
               half_m: float = 0.2, step_m: float = 0.05, colour=GREEN) -> np.ndarray:
    """``rgb`` with a square grid (``2 half_m`` wide, lines every ``step_m``) of the plane ``n . p = h`` around
    ``centre`` (3,) drawn as the camera sees it: how the fitted support lies in the image."""
    from artifacts.geometry import plane_basis

    cv2 = _cv2()
    out = np.ascontiguousarray(np.array(rgb, np.uint8))
    n = np.asarray(n, np.float64)
    c = np.asarray(centre, np.float64) - (n @ centre - h) * n
    e1, e2 = plane_basis(n)
    ks = np.arange(-half_m, half_m + 1e-9, step_m)
    col = tuple(int(x) for x in colour)
    for a, b in ((e1, e2), (e2, e1)):
        for k in ks:
            seg = np.array([c + k * a - half_m * b, c + k * a + half_m * b])
            uv, z = project_points(seg, K, T_world_cam)
            if (z > 0.05).all():
                p, q = np.round(uv).astype(int)
                cv2.line(out, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), col, 1, cv2.LINE_AA)
    return out


def zoom_on(img: np.ndarray, region: np.ndarray, margin: float = 0.6, max_side: int = 320) -> np.ndarray:
    """The part of ``img`` (H, W, 3) around the (H, W) bool ``region`` (grown by ``margin`` of its size on each
    side), scaled to ``max_side`` pixels at most (up or down); ``img`` itself when ``region`` is empty."""
    cv2 = _cv2()
    ys, xs = np.nonzero(region)
    if not len(ys):
        return img
    H, W = region.shape
    my, mx = int(margin * (ys.max() - ys.min() + 10)), int(margin * (xs.max() - xs.min() + 10))
    y0, y1, x0, x1 = max(ys.min() - my, 0), min(ys.max() + my + 1, H), max(xs.min() - mx, 0), min(xs.max() + mx + 1, W)
    crop = np.ascontiguousarray(img[y0:y1, x0:x1])
    f = max_side / max(crop.shape[:2])
    return cv2.resize(crop, (max(1, int(crop.shape[1] * f)), max(1, int(crop.shape[0] * f))),
                      interpolation=cv2.INTER_NEAREST if f > 1 else cv2.INTER_AREA)


def _layers(layers: Sequence[Layer]) -> list[tuple[np.ndarray, tuple[int, int, int], str]]:
    out = []
    for layer in layers:
        P, colour, label = (*layer, "")[:3]
        out.append((np.asarray(P, np.float64).reshape(-1, 3), tuple(int(c) for c in colour), str(label)))
    return out


def _nice_length(span_m: float) -> float:
    """A 1-2-5 length near a fifth of ``span_m``."""
    target = max(span_m / 5, 1e-4)
    e = 10 ** np.floor(np.log10(target))
    return float(min((m * e for m in (1, 2, 5, 10)), key=lambda v: abs(v - target)))


def _length_label(m: float) -> str:
    return f"{m * 100:g} cm" if m < 1 else f"{m:g} m"


def _scale_bar(img: np.ndarray, px_per_m: float) -> None:
    cv2 = _cv2()
    h, w = img.shape[:2]
    L = _nice_length(w / px_per_m)
    n = int(round(L * px_per_m))
    x1, y = w - 8, h - 8
    cv2.line(img, (x1 - n, y), (x1, y), _INK, 2)
    for x in (x1 - n, x1):
        cv2.line(img, (x, y - 4), (x, y + 2), _INK, 1)
    s = _length_label(L)
    _text(img, s, (x1 - n // 2 - _text_w(s) // 2, y - 6))


def _axes(img: np.ndarray, screen: np.ndarray, names: str = "xyz") -> None:
    """World axes drawn from the bottom-left corner; ``screen`` (3, 2) the on-screen (right, up) of x, y, z."""
    cv2 = _cv2()
    h = img.shape[0]
    o = np.array([28.0, h - 26.0])
    for k, col in enumerate((RED, (0, 160, 0), BLUE)):
        d = np.asarray(screen[k], float)
        if np.linalg.norm(d) < 0.15:  # seen end-on: a dot
            cv2.circle(img, tuple(int(v) for v in o), 3, col, -1)
            _text(img, names[k], (o[0] + 4, o[1] + 12), col)
            continue
        tip = o + 20 * np.array([d[0], -d[1]])
        cv2.arrowedLine(img, tuple(int(v) for v in o), tuple(int(v) for v in tip), col, 2, cv2.LINE_AA,
                        tipLength=0.3)
        lab = tip + 8 * np.array([d[0], -d[1]]) / np.linalg.norm(d) + np.array([-3, 4])
        _text(img, names[k], lab, col)


def _splat(img: np.ndarray, u: np.ndarray, v: np.ndarray, col: np.ndarray, radius: np.ndarray) -> None:
    """Square dots of ``radius`` pixels, in the given order (later ones overwrite)."""
    h, w = img.shape[:2]
    for r in range(int(radius.max(initial=0)) + 1):
        for du in range(-r, r + 1):
            for dv in range(-r, r + 1):
                if max(abs(du), abs(dv)) != r:
                    continue
                sel = radius >= r
                uu, vv = u[sel] + du, v[sel] + dv
                ok = (uu >= 0) & (uu < w) & (vv >= 0) & (vv < h)
                img[vv[ok], uu[ok]] = col[sel][ok]
    # Draw order across rings would let a far point's ring cover a near centre: repaint the centres last.
    ok = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    img[v[ok], u[ok]] = col[ok]


def _shade(col: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Colours (N, 3) darkened with distance from the viewer (``depth`` (N,), larger is nearer): 55-100 %."""
    if len(depth) == 0:
        return col
    lo, hi = np.percentile(depth, [2, 98])
    if hi - lo < 1e-9:  # all at one depth (a flat view, a lone marker): nothing to shade
        return col.clip(0, 255).astype(np.uint8)
    s = 0.55 + 0.45 * np.clip((depth - lo) / (hi - lo), 0, 1)
    return (col * s[:, None]).clip(0, 255).astype(np.uint8)


def _radius(n: int) -> int:
    # A footprint's few dozen points stay visible next to 20 000 scene points; a lone marker more so.
    return 4 if n <= 3 else 2 if n < 400 else 1


def _render(layers, w: int, h: int, right: np.ndarray, up: np.ndarray, towards: np.ndarray,
            frame: np.ndarray | None):
    """Points of ``layers`` on white (h, w); returns (img, pixels per metre, world (N, 3) -> pixels (N, 2))."""
    img = np.full((h, w, 3), 255, np.uint8)
    pts = [P for P, _, _ in layers]
    allp = np.concatenate([P for P in pts if len(P)] or [np.zeros((1, 3))])
    F = np.asarray(frame, np.float64).reshape(-1, 3) if frame is not None and len(frame) else allp
    x, y = F @ right, F @ up
    q = (1, 99) if frame is None else (0, 100)  # robust framing: a few stray points do not shrink everything
    lo = np.array([np.percentile(x, q[0]), np.percentile(y, q[0])])
    hi = np.array([np.percentile(x, q[1]), np.percentile(y, q[1])])
    pad = 0.15 * max(hi[0] - lo[0], hi[1] - lo[1]) if frame is not None else 0.0
    lo, hi = lo - pad, hi + pad
    f = 0.9 * min(w / max(hi[0] - lo[0], 1e-6), (h - 20) / max(hi[1] - lo[1], 1e-6))
    mid = (lo + hi) / 2
    P = np.concatenate(pts) if pts else np.zeros((0, 3))
    col = np.concatenate([np.tile(np.asarray(c, np.float64), (len(Pi), 1)) for Pi, c, _ in layers] or
                         [np.zeros((0, 3))])
    rad = np.concatenate([np.full(len(Pi), _radius(len(Pi))) for Pi, _, _ in layers] or [np.zeros(0, int)])
    dep = P @ towards
    col = _shade(col, dep)

    def to_px(Q: np.ndarray) -> np.ndarray:
        Q = np.asarray(Q, np.float64).reshape(-1, 3)
        return np.stack([w / 2 + f * (Q @ right - mid[0]), (h - 14) / 2 - f * (Q @ up - mid[1])], 1)

    uv = np.round(to_px(P)).astype(int)
    order = np.argsort(dep, kind="stable")  # painter's order: nearer points last
    _splat(img, uv[order, 0], uv[order, 1], col[order], rad[order])
    return img, f, to_px


def scatter_render(layers: Sequence[Layer], size: tuple[int, int] = (400, 300), azimuth_deg: float = -60.0,
                   elevation_deg: float = 30.0, frame: np.ndarray | None = None, legend: bool = True,
                   title: str = "") -> np.ndarray:
    """Orthographic render of world point clouds: ``layers`` of ((N, 3) metres, RGB colour[, label]).

    Viewed from ``azimuth_deg`` about world z and ``elevation_deg`` above the xy plane (z up on screen);
    nearer points drawn last and brighter (depth shading), small layers (< 400 points) in bigger dots.
    ``frame``: points (M, 3) to frame (with a margin; others may fall outside), else all points' 1-99 %.
    World axes bottom left, a scale bar bottom right; with ``legend`` a strip naming each labelled layer below.
    Returns (h', w, 3) uint8 RGB for ``size`` = (w, h), h' = h plus the legend strip.
    """
    w, h = size
    L = _layers(layers)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    # Screen axes: right, up, and towards the viewer (for the depth order).
    right = np.array([-np.sin(az), np.cos(az), 0.0])
    towards = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.cross(towards, right)
    img, f, _ = _render(L, w, h, right, up, towards, frame)
    _axes(img, np.stack([[right[k], up[k]] for k in range(3)]))
    _scale_bar(img, f)
    if title:
        _text(img, title, (6, 14))
    items = [(lab, c) for P, c, lab in L if lab]
    return with_legend(img, items) if legend and items else img


def path_views(P_world: np.ndarray, paths: Sequence[Layer], clouds: Sequence = (), size: int = 320,
               legend: bool = True, margin_m: float | None = None) -> np.ndarray:
    """Two orthographic views side by side, front (x right, z up) and top (x right, y up), of the scene (grey,
    shaded by depth), object ``clouds`` ((N, 3) arrays, orange, or (P, colour, label)) and ``paths`` ((K, 3)
    points, colour[, label]) as polylines from a green dot (start) to a black one (end); axes, a scale bar
    and a legend strip. ``margin_m``: show only the scene within this distance of the paths' and clouds' box
    (the obstacles that matter, at a scale where the object is seen). Returns (size + legend, 2 size + 4, 3)."""
    cv2 = _cv2()
    cl = [c if isinstance(c, tuple) else (c, ORANGE, "object") for c in clouds]
    P_scene = np.asarray(P_world, np.float64).reshape(-1, 3)
    near = [np.asarray(p, np.float64).reshape(-1, 3) for p in [*(c[0] for c in cl), *(p[0] for p in paths)]]
    near = np.concatenate([p for p in near if len(p)] or [np.zeros((0, 3))])
    if margin_m is not None and len(near):
        lo, hi = near.min(0) - margin_m, near.max(0) + margin_m
        P_scene = P_scene[np.all((P_scene >= lo) & (P_scene <= hi), axis=1)]
    scene = (P_scene, GREY, "scene")
    L = _layers([scene, *cl])
    paths = _layers(paths)
    allp = np.concatenate([P for P, _, _ in L + paths if len(P)] or [np.zeros((1, 3))])
    lo, hi = np.percentile(allp, 1, axis=0), np.percentile(allp, 99, axis=0)
    for p, _, _ in paths:  # always frame the paths whole
        if len(p):
            lo, hi = np.minimum(lo, p.min(0)), np.maximum(hi, p.max(0))
    views = []
    ex, ey, ez = np.eye(3)
    for right, up, towards, name in ((ex, ez, -ey, "front (from -y)"), (ex, ey, ez, "top (from +z)")):
        frame = np.array([lo, hi, [lo[0], hi[1], lo[2]], [hi[0], lo[1], hi[2]]])
        img, f, to_px = _render(L, size, size, right, up, towards, frame)
        for p, col, _ in paths:
            if len(p):
                uv = np.round(to_px(p)).astype(np.int32)
                cv2.polylines(img, [uv.reshape(-1, 1, 2)], False, col, 2, cv2.LINE_AA)
                cv2.circle(img, tuple(int(v) for v in uv[0]), 5, (0, 160, 0), -1)
                cv2.circle(img, tuple(int(v) for v in uv[-1]), 5, (0, 0, 0), -1)
        _axes(img, np.stack([[right[k], up[k]] for k in range(3)]))
        _scale_bar(img, f)
        _text(img, name, (6, 14))
        cv2.rectangle(img, (0, 0), (size - 1, size - 1), (200, 200, 200), 1)
        views.append(img)
    out = stack_h(*views)
    items = [(lab, c) for P, c, lab in L + paths if lab and len(P)] + [("start", (0, 160, 0)), ("end", (0, 0, 0))]
    return with_legend(out, items) if legend else out


def histogram(values: Sequence[float], edges: Sequence[float], title: str, xlabel: str,
              size: tuple[int, int] = (300, 190), colour=BLUE) -> np.ndarray:
    """A bar chart (h, w, 3) uint8 of ``values`` counted in the bins ``edges`` (the last bin also holds
    everything above it, labelled '>='), with the count over each bar, the bins' edges and ``xlabel`` below."""
    cv2 = _cv2()
    w, h = size
    e = np.asarray(edges, np.float64)
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], np.float64)
    counts = np.histogram(np.clip(v, e[0], e[-1] - 1e-9), bins=e)[0] if len(e) > 1 else np.zeros(0, int)
    img = np.full((h, w, 3), 255, np.uint8)
    x0, x1, y0, y1 = 30, w - 8, 22, h - 34  # plot box: left, right, top, bottom
    _text(img, title, (6, 14))
    cv2.line(img, (x0, y1), (x1, y1), _INK, 1)
    cv2.line(img, (x0, y0), (x0, y1), _INK, 1)
    top = max(int(counts.max(initial=0)), 1)
    _text(img, str(top), (4, y0 + 8))
    _text(img, "0", (18, y1))
    n = max(len(counts), 1)
    bw = (x1 - x0) / n
    for i, c in enumerate(counts):
        xa, xb = int(x0 + i * bw + 1), int(x0 + (i + 1) * bw - 1)
        ya = int(y1 - (y1 - y0 - 12) * c / top)
        if c:
            cv2.rectangle(img, (xa, ya), (xb, y1 - 1), colour, -1)
            _text(img, str(int(c)), ((xa + xb) // 2 - _text_w(str(int(c))) // 2, ya - 3))
    step = max(1, int(np.ceil(n / 8)))
    for i in range(0, n, step):
        x = int(x0 + i * bw)
        cv2.line(img, (x, y1), (x, y1 + 3), _INK, 1)
        _text(img, f"{e[i]:g}", (x - _text_w(f"{e[i]:g}") // 2, y1 + 15))
    xlabel = f"{xlabel} (last bar: >= {e[-2]:g})" if len(e) > 2 else xlabel
    _text(img, xlabel, (w // 2 - _text_w(xlabel) // 2, h - 5))
    return img
