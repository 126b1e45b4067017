#!/usr/bin/env python3
"""Check `nonexp render` and `nonexp export --mitsuba` against Mitsuba 3 (scalar_rgb).

  python3 tools/mitsuba_validate.py [--nonexp target/release/nonexp] [--out out/mitsuba_validate]
      [--res 200x200] [--spp 32] [--threads 2] [--grid-res 32] [--seeds 17,123457]
      [--min-speedup 10] [--max-ratio 1.3] [--max-z 4] [--mitsuba-only] [--json FILE]

Needs `pip install mitsuba numpy` and a release build of nonexp (cargo build --release -p
nonexp-cli). Exit status: 0 everything agrees; 1 a check failed (listed at the end); 2 setup
error (Mitsuba, numpy or the nonexp binary missing, a command failed).

1. The Mitsuba half against closed forms, on a small asymmetric grid (8^3, off the origin) seen
   by a tilted camera in a non-square image, exported with `nonexp export --mitsuba`:
   - lookups: Mitsuba's gridvolume, with the scene's to_world, returns at every voxel centre the
     value that `nonexp export --npy` wrote for that voxel (sigma_t and the RGB albedo);
   - absorption: with albedo 0, no sun and environment 1, a pixel is the mean transmittance over
     its area, computed here by an exact voxel walk in numpy from the camera flags (our pinhole
     convention: vertical field of view, row 0 at the top); per-pixel z-scores against the
     Bernoulli noise of Mitsuba's estimate;
   - white furnace: with albedo 1 under environment 0.5 every pixel is 0.5.
2. city-building: `nonexp scene`, `nonexp voxelize --res N --isotropic`, `nonexp export
   --mitsuba` (its camera and lights are the defaults of `nonexp render`, read back from the
   scene and passed explicitly everywhere). Mitsuba renders the mesh (path, one twosided diffuse
   obj shape per `usemtl`, flat normals) and the grid (volpath); `nonexp render` renders both
   (`--exp` for the grid). Two seeds, far apart, for every image.
3. Comparison per renderer pair: channel means, pixel MSE, MSE of 4x4 block means across
   renderers against the noise floor (the mean of the two renderers' seed-to-seed block MSEs):
   their ratio is about 1 when the two agree; a z-score of the image means (standard error
   from the seed-to-seed block differences). Timing: wall time of the render alone and samples/s
   at equal spp, image size and threads; the grid's speed-up must reach --min-speedup.

Known difference: by default `nonexp render` starts the rays leaving a scattering event in a
grid one voxel further on (the paper's rule against light leaking through a surface); Mitsuba
starts them at the event. On city-building 32^3 that makes nonexp's grid image about 12%
brighter, far beyond noise, so the grid is rendered with `--scatter-offset 0` here (the default
of --grid-flags), which is Mitsuba's rule.
"""
import argparse, json, os, re, resource, shlex, struct, subprocess, sys, time
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class SetupError(Exception):
    pass


def vec(text):
    return [float(x) for x in re.split(r"[,\s]+", text.strip()) if x]


def flag(v):
    return ",".join(repr(float(x)) for x in v)


# --- files -------------------------------------------------------------------------------------

def write_vol(path, data, bbox):
    """A float32 .vol: data indexed [z, y, x] or [z, y, x, c]."""
    d = np.asarray(data, np.float32)
    ch = 1 if d.ndim == 3 else d.shape[3]
    nz, ny, nx = d.shape[:3]
    with open(path, "wb") as f:
        f.write(b"VOL\x03" + struct.pack("<i3ii6f", 1, nx, ny, nz, ch, *bbox))
        f.write(d.astype("<f4").tobytes())


def read_exr(path):
    return np.array(mi.Bitmap(path), np.float64)[..., :3]


def write_png(path, img):
    b = mi.Bitmap(np.ascontiguousarray(img, np.float32))
    b.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, srgb_gamma=True).write(path)


def split_obj(obj, out_dir):
    """One OBJ per `usemtl` (vertices renumbered) and its Kd from the MTL (0.5 grey without)."""
    verts, groups, libs, cur = [], {}, [], None
    for line in open(obj):
        p = line.split()
        if not p:
            continue
        if p[0] == "v":
            verts.append(p[1:4])
        elif p[0] == "f":
            idx = [int(t.split("/")[0]) for t in p[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            groups.setdefault(cur, []).extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
        elif p[0] == "usemtl":
            cur = " ".join(p[1:])
        elif p[0] == "mtllib":
            libs.append(os.path.join(os.path.dirname(obj), " ".join(p[1:])))
    kd, name = {}, None
    for lib in libs:
        for line in open(lib):
            p = line.split()
            if len(p) >= 2 and p[0] == "newmtl":
                name = " ".join(p[1:])
            elif len(p) >= 4 and p[0] == "Kd" and name is not None:
                kd[name] = [float(x) for x in p[1:4]]
    parts = []
    for n, (material, faces) in enumerate(groups.items()):
        used = sorted({i for f in faces for i in f})
        new = {old: k + 1 for k, old in enumerate(used)}
        path = os.path.join(out_dir, f"part{n}.obj")
        with open(path, "w") as o:
            o.writelines(f"v {' '.join(verts[i])}\n" for i in used)
            o.writelines(f"f {new[a]} {new[b]} {new[c]}\n" for a, b, c in faces)
        parts.append((path, kd.get(material, [0.5, 0.5, 0.5]), material, len(faces)))
    return parts


# --- scenes ------------------------------------------------------------------------------------

def scene_view(xml_path):
    """Camera, lights and settings of an exported scene, as `nonexp render` flags."""
    root = ET.parse(xml_path).getroot()
    sensor = root.find("sensor")
    props = {e.get("name"): e.get("value") for e in sensor.iter() if e.get("name")}
    look = sensor.find("transform/lookat")
    view = {"eye": vec(look.get("origin")), "target": vec(look.get("target")),
            "up": vec(look.get("up")), "fov": float(props["fov"]), "fov_axis": props["fov_axis"],
            "res": f"{props['width']}x{props['height']}", "max_depth": int(root.find("integrator/integer[@name='max_depth']").get("value"))}
    sun = root.find("emitter[@type='directional']")
    view["sun"] = vec(sun.find("vector").get("value")) if sun is not None else None
    view["sun_irradiance"] = vec(sun.find("rgb").get("value")) if sun is not None else None
    view["env"] = vec(root.find("emitter[@type='constant']/rgb").get("value"))
    return view


def nonexp_view_flags(view):
    f = [f"--eye={flag(view['eye'])}", f"--target={flag(view['target'])}", f"--up={flag(view['up'])}",
         "--fov", repr(view["fov"]), "--res", view["res"], "--max-depth", str(view["max_depth"]),
         f"--env={flag(view['env'])}"]
    if view["sun"] is None:
        return f + ["--no-sun"]
    return f + [f"--sun={flag(view['sun'])}", f"--sun-irradiance={flag(view['sun_irradiance'])}"]


def mesh_scene_xml(grid_xml, parts, out_path):
    """The exported grid scene with the medium and its cube replaced by the mesh's parts and
    volpath by path: sensor, film, sampler and emitters stay exactly as exported."""
    tree = ET.parse(grid_xml)
    root = tree.getroot()
    for child in list(root):
        if child.tag == "medium" or (child.tag == "shape" and child.get("type") == "cube"):
            root.remove(child)
    root.find("integrator").set("type", "path")
    for path, kd, _, _ in parts:
        shape = ET.SubElement(root, "shape", type="obj")
        ET.SubElement(shape, "string", name="filename", value=os.path.abspath(path))
        ET.SubElement(shape, "boolean", name="face_normals", value="true")
        two = ET.SubElement(shape, "bsdf", type="twosided")
        diffuse = ET.SubElement(two, "bsdf", type="diffuse")
        ET.SubElement(diffuse, "rgb", name="reflectance", value=", ".join(map(str, kd)))
    tree.write(out_path)


# --- running -----------------------------------------------------------------------------------

def run(cmd, **kw):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if r.returncode != 0:
        raise SetupError(f"command failed ({r.returncode}): {' '.join(map(str, cmd))}\n{r.stderr}")
    return r.stdout


def mitsuba_render(xml_path, seed, spp, out_exr):
    scene = mi.load_file(xml_path)
    cpu0, t0 = time.process_time(), time.perf_counter()
    img = mi.render(scene, seed=seed, spp=spp)
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    mi.util.write_bitmap(out_exr, img, write_async=False)
    return np.array(img, np.float64)[..., :3], {"wall_s": wall, "cpu_s": cpu}


def nonexp_render(nonexp, scene, view, seed, spp, threads, out_exr, extra):
    stats = out_exr[:-4] + ".json"
    cmd = [nonexp, "render", scene, "-o", out_exr, "--spp", spp, "--seed", seed, "--threads", threads,
           "--stats", stats] + nonexp_view_flags(view) + extra
    cpu0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    run(cmd)
    wall, cpu1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    s = json.load(open(stats))
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return read_exr(out_exr), {"wall_s": s["wall_s"], "process_wall_s": wall, "process_cpu_s": cpu, "threads": s["threads"]}


# --- closed forms ------------------------------------------------------------------------------

def camera_rays(view, w, h, sub):
    """Directions through sub x sub stratified points of every pixel, shape (h, w, sub*sub, 3),
    by the pinhole model of `nonexp render` (simd/src/camera.rs), written out here from it."""
    eye, target, up = (np.array(view[k], float) for k in ("eye", "target", "up"))
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    up2 = np.cross(right, fwd)
    th = np.tan(np.radians(view["fov"]) / 2)
    s = (np.arange(sub) + 0.5) / sub
    x = (np.arange(w)[None, :, None, None] + s[None, None, None, :]) * np.ones((h, 1, sub, 1))
    y = (np.arange(h)[:, None, None, None] + s[None, None, :, None]) * np.ones((1, w, 1, sub))
    px = (x / w * 2 - 1) * th * w / h
    py = (1 - y / h * 2) * th
    d = fwd + px[..., None] * right + py[..., None] * up2
    d = d.reshape(h, w, sub * sub, 3)
    return eye, d / np.linalg.norm(d, axis=-1, keepdims=True)


def optical_depth(eye, dirs, sigma, lo, vs):
    """Exact integral of the nearest-neighbour sigma_t (indexed [z, y, x]) along each ray."""
    n = sigma.shape[0]
    hi = lo + n * vs
    d = dirs.reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t_lo, t_hi = (lo - eye) * inv, (hi - eye) * inv
        t0 = np.max(np.minimum(t_lo, t_hi), axis=1).clip(min=0)
        t1 = np.min(np.maximum(t_lo, t_hi), axis=1)
        planes = lo[None, :] + vs * np.arange(n + 1)[:, None]  # [plane, axis]
        ts = ((planes[None, :, :] - eye[None, None, :]) * inv[:, None, :]).reshape(len(d), -1)
    ts = np.where(np.isfinite(ts), ts, t0[:, None])
    ts = np.sort(np.clip(np.concatenate([t0[:, None], ts, t1[:, None]], 1), t0[:, None], np.maximum(t0, t1)[:, None]), 1)
    mid = 0.5 * (ts[:, 1:] + ts[:, :-1])
    dt = np.diff(ts, axis=1)
    p = eye[None, None, :] + mid[..., None] * d[:, None, :]
    ijk = np.clip(np.floor((p - lo) / vs).astype(int), 0, n - 1)
    tau = (sigma[ijk[..., 2], ijk[..., 1], ijk[..., 0]] * dt).sum(1)
    return tau.reshape(dirs.shape[:-1])


def self_checks(a, nonexp, out):
    """The Mitsuba half on closed forms: lookups, absorption, white furnace."""
    d = os.path.join(out, "closed_form")
    os.makedirs(d, exist_ok=True)
    n, vs, lo = 8, 0.2, np.array([-0.3, 0.2, 0.1])
    sigma = np.zeros((n, n, n), np.float32)  # [z, y, x]
    sigma[:, :, :3] = 2.0 + np.arange(3)[None, None, :]
    sigma[:4, 5:, :] = 6.0
    sigma[6:, :2, 5:] = 12.0
    write_vol(os.path.join(d, "sigma.vol"), sigma, list(lo) + list(lo + n * vs))
    grid = os.path.join(d, "grid.nxg")
    run([nonexp, "import", os.path.join(d, "sigma.vol"), "-o", grid])
    w, h, spp = 48, 32, 256
    view = {"eye": [2.6, 1.9, -2.2], "target": [0.55, 0.95, 0.95], "up": [0.15, 1.0, 0.0],
            "fov": 35.0, "res": f"{w}x{h}", "max_depth": -1, "sun": None, "env": [1.0, 1.0, 1.0]}
    checks = {}

    # Lookups: .vol through Mitsuba against .npy, every voxel centre.
    vol_dir = os.path.join(d, "absorb")
    run([nonexp, "export", grid, "--mitsuba", vol_dir, "--npy", vol_dir] + nonexp_view_flags(view) + ["--spp", spp])
    xml = os.path.join(vol_dir, "scene.xml")
    checks["lookups"] = lookup_check(xml, vol_dir)

    # Absorption: albedo 0.
    write_vol(os.path.join(vol_dir, "albedo.vol"), np.zeros((n, n, n, 3)), list(lo) + list(lo + n * vs))
    img, _ = mitsuba_render(xml, a.seeds[0], spp, os.path.join(d, "absorb.exr"))
    def closed_form(v):
        eye, dirs = camera_rays(v, w, h, 16)
        return np.stack([np.exp(-optical_depth(eye, row, sigma.astype(float), lo, vs)).mean(-1) for row in dirs])

    def z_scores(t):
        """Per pixel and channel, against the Bernoulli noise of spp escapes, where informative."""
        inside = (t > 0.01) & (t < 0.99)
        sd = np.sqrt(np.where(inside, t * (1 - t), 1.0) / spp)
        return ((img - t[..., None]) / sd[..., None])[inside]

    t = closed_form(view)
    z = z_scores(t)
    # The same test against the image a horizontal field of view would give: it must fail.
    horizontal = dict(view, fov=float(np.degrees(2 * np.arctan(np.tan(np.radians(view["fov"]) / 2) * h / w))))
    z_x = z_scores(closed_form(horizontal))
    # Pixels whose neighbourhood misses the box entirely show the environment exactly.
    pad = np.pad(t, 1, constant_values=1.0)
    miss = np.all([pad[1 + dy:h + 1 + dy, 1 + dx:w + 1 + dx] == 1.0 for dy in (-1, 0, 1) for dx in (-1, 0, 1)], 0)
    checks["absorption"] = {
        "pixels": int(t.size), "informative_values": int(z.size),
        "mean_mitsuba": float(img.mean()), "mean_closed_form": float(t.mean()),
        "max_abs_z": float(np.abs(z).max()), "mean_z": float(z.mean()), "mean_z2": float((z ** 2).mean()),
        "mean_z2_if_fov_axis_were_x": float((z_x ** 2).mean()),
        "max_abs_diff_where_missed": float(np.abs(img[miss] - 1).max()) if miss.any() else 0.0,
        "fraction_missed": float(miss.mean()),
    }
    c = checks["absorption"]
    c["ok"] = bool(c["max_abs_z"] < 5.5 and abs(c["mean_z2"] - 1) < 0.15 and abs(c["mean_z"]) < 4 / np.sqrt(z.size)
                   and c["mean_z2_if_fov_axis_were_x"] > 3 and c["max_abs_diff_where_missed"] < 1e-6)
    write_png(os.path.join(d, "absorb.png"), np.concatenate([img, np.repeat(t[..., None], 3, -1)], 1))

    # White furnace: albedo 1 under environment 0.5.
    furnace_dir = os.path.join(d, "furnace")
    fview = dict(view, env=[0.5, 0.5, 0.5])
    run([nonexp, "export", grid, "--mitsuba", furnace_dir] + nonexp_view_flags(fview) + ["--spp", 64])
    write_vol(os.path.join(furnace_dir, "albedo.vol"), np.ones((n, n, n, 3)), list(lo) + list(lo + n * vs))
    img, _ = mitsuba_render(os.path.join(furnace_dir, "scene.xml"), a.seeds[0], 64, os.path.join(d, "furnace.exr"))
    se = img.std() / np.sqrt(img.size)
    checks["furnace"] = {"mean": float(img.mean()), "expected": 0.5, "standard_error": float(se),
                         "max_abs_diff_where_missed": float(np.abs(img[miss] - 0.5).max()) if miss.any() else 0.0}
    f = checks["furnace"]
    f["ok"] = bool(abs(f["mean"] - 0.5) < 4 * se + 1e-6 and f["max_abs_diff_where_missed"] < 1e-6)
    write_png(os.path.join(d, "furnace.png"), img)
    return checks


def lookup_check(xml_path, npy_dir):
    """Mitsuba's lookups of the exported volumes at every voxel centre against the .npy files."""
    root = ET.parse(xml_path).getroot()
    sig = np.load(os.path.join(npy_dir, "sigma_t.npy"))
    n = sig.shape[0]
    occupied = sig > 0
    names = ["albedo_r", "albedo_g", "albedo_b"]
    have_albedo = all(os.path.exists(os.path.join(npy_dir, c + ".npy")) for c in names)
    alb = np.stack([np.load(os.path.join(npy_dir, c + ".npy")) for c in names], -1) if have_albedo else None
    out = {}
    for vol in root.iter("volume"):
        name = vol.get("name")
        m = np.array(vec(vol.find("transform/matrix").get("value"))).reshape(4, 4)
        props = {e.get("name"): e.get("value") for e in vol if e.get("name")}
        gv = mi.load_dict({"type": "gridvolume", "filter_type": props["filter_type"],
                           "filename": os.path.join(os.path.dirname(xml_path), props["filename"]),
                           "to_world": mi.ScalarTransform4f(m.tolist())})
        lo, edge = m[:3, 3], np.diag(m)[:3]
        it = mi.Interaction3f()
        got = np.zeros((n, n, n, 3))
        for k in range(n):
            for j in range(n):
                for i in range(n):
                    it.p = mi.ScalarPoint3f(*(lo + (np.array([i, j, k]) + 0.5) / n * edge))
                    got[k, j, i] = np.broadcast_to(np.array(gv.eval(it), float), 3)
        want = np.repeat(sig[..., None], 3, -1) if name == "sigma_t" else alb
        if want is None:  # the default albedo where the grid has none
            want = np.full((n, n, n, 3), 0.75)
        bad = np.abs(got - want)[occupied if name != "sigma_t" else np.ones_like(occupied)]
        out[name] = {"voxels": int(bad.shape[0]), "max_abs_diff": float(bad.max())}
    out["ok"] = all(v["max_abs_diff"] <= 1e-6 * max(1.0, float(sig.max())) for v in out.values() if isinstance(v, dict))
    return out


# --- comparison --------------------------------------------------------------------------------

def blocks(img, b=4):
    h, w = (img.shape[0] // b) * b, (img.shape[1] // b) * b
    return img[:h, :w].reshape(h // b, b, w // b, b, 3).mean((1, 3))


def compare(x1, x2, y1, y2, a):
    """x = Mitsuba, y = nonexp, two seeds each."""
    bx1, bx2, by1, by2 = (blocks(i) for i in (x1, x2, y1, y2))
    mse = lambda p, q: float(((p - q) ** 2).mean())
    floor = 0.5 * (mse(bx1, bx2) + mse(by1, by2))
    cross = 0.25 * (mse(bx1, by1) + mse(bx1, by2) + mse(bx2, by1) + mse(bx2, by2))
    k = bx1.shape[0] * bx1.shape[1]
    se2 = ((bx1 - bx2).reshape(-1, 3).var(0) + (by1 - by2).reshape(-1, 3).var(0)) / (4 * k)
    diff = (x1 + x2).reshape(-1, 3).mean(0) / 2 - (y1 + y2).reshape(-1, 3).mean(0) / 2
    z = diff / np.sqrt(se2)
    r = {
        "mean_mitsuba": ((x1 + x2) / 2).reshape(-1, 3).mean(0).tolist(),
        "mean_nonexp": ((y1 + y2) / 2).reshape(-1, 3).mean(0).tolist(),
        "mean_z": z.tolist(),
        "pixel_mse": mse(x1, y1), "pixel_mse_noise_mitsuba": mse(x1, x2), "pixel_mse_noise_nonexp": mse(y1, y2),
        "block_mse": cross, "block_mse_noise": floor, "block_ratio": cross / floor if floor > 0 else float("inf"),
        "blocks": k,
    }
    r["ok"] = bool(r["block_ratio"] <= a.max_ratio and max(abs(c) for c in r["mean_z"]) <= a.max_z)
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nonexp", default=os.path.join(ROOT, "target", "release", "nonexp"))
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "mitsuba_validate"))
    ap.add_argument("--res", default="200x200")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--grid-res", type=int, default=32)
    ap.add_argument("--seeds", default="17,123457", help="two seeds, far apart")
    ap.add_argument("--min-speedup", type=float, default=10.0)
    ap.add_argument("--max-ratio", type=float, default=1.3, help="largest block MSE / noise floor")
    ap.add_argument("--max-z", type=float, default=4.0, help="largest |z| of a channel mean")
    ap.add_argument("--grid-flags", default="--scatter-offset 0", help="more flags for 'nonexp render' of the grid")
    ap.add_argument("--mitsuba-only", action="store_true", help="closed forms and Mitsuba renders only (NOT a validation)")
    ap.add_argument("--json", help="figures as JSON (default OUT/summary.json)")
    a = ap.parse_args()
    a.seeds = [int(s) for s in a.seeds.split(",")]
    try:
        return validate(a)
    except SetupError as e:
        print(f"mitsuba_validate: {e}", file=sys.stderr)
        return 2


def setup(a):
    global mi, np, dr
    try:
        import numpy as np
        import mitsuba as mi
        import drjit as dr
    except ImportError as e:
        raise SetupError(f"{e}: install Mitsuba 3 and numpy with 'pip install mitsuba numpy'")
    try:
        mi.set_variant("scalar_rgb")
    except Exception as e:
        raise SetupError(f"Mitsuba's scalar_rgb variant is not available: {e}")
    mi.set_log_level(mi.LogLevel.Warn)
    dr.set_thread_count(a.threads)
    if len(a.seeds) != 2 or a.seeds[0] == a.seeds[1]:
        raise SetupError("--seeds needs two different seeds")
    if not os.access(a.nonexp, os.X_OK):
        raise SetupError(f"{a.nonexp}: no nonexp binary (cargo build --release -p nonexp-cli)")
    has_render = subprocess.run([a.nonexp, "render", "--help"], capture_output=True).returncode == 0
    if not has_render and not a.mitsuba_only:
        raise SetupError(f"{a.nonexp} has no 'render' command; --mitsuba-only checks the Mitsuba half alone")
    return has_render


def validate(a):
    setup(a)
    out = a.out
    os.makedirs(out, exist_ok=True)
    nx = a.nonexp
    fig = {"mitsuba": mi.__version__, "variant": mi.variant(), "threads": a.threads, "res": a.res,
           "spp": a.spp, "grid_res": a.grid_res, "seeds": a.seeds, "load_average_before": os.getloadavg()}
    print("closed forms (Mitsuba half) ...", flush=True)
    fig["closed_form"] = self_checks(a, nx, out)

    print("city-building: scene, voxelization, export ...", flush=True)
    obj = os.path.join(out, "scene.obj")
    run([nx, "scene", "city-building", "-o", obj])
    grid = os.path.join(out, f"grid{a.grid_res}.nxg")
    run([nx, "voxelize", obj, "--res", a.grid_res, "--isotropic", "-o", grid])
    mdir, ndir = os.path.join(out, "mitsuba_scene"), os.path.join(out, "npy")
    run([nx, "export", grid, "--mitsuba", mdir, "--npy", ndir, "--res", a.res, "--spp", a.spp])
    grid_xml = os.path.join(mdir, "scene.xml")
    view = scene_view(grid_xml)
    fig["view"] = view
    fig["lookups"] = lookup_check(grid_xml, ndir)
    parts_dir = os.path.join(out, "mesh_parts")
    os.makedirs(parts_dir, exist_ok=True)
    parts = split_obj(obj, parts_dir)
    mesh_xml = os.path.join(mdir, "mesh_scene.xml")
    mesh_scene_xml(grid_xml, parts, mesh_xml)
    fig["mesh_parts"] = [{"material": m, "kd": kd, "triangles": t} for _, kd, m, t in parts]
    w, h = (int(v) for v in a.res.split("x"))
    samples = w * h * a.spp

    images, timing = {}, {}
    for kind, xml in (("mesh", mesh_xml), ("grid", grid_xml)):
        for s in a.seeds:
            print(f"Mitsuba {kind}, seed {s} ...", flush=True)
            img, t = mitsuba_render(xml, s, a.spp, os.path.join(out, f"mitsuba_{kind}_{s}.exr"))
            images[("mitsuba", kind, s)] = img
            timing.setdefault(f"mitsuba_{kind}", []).append(t)
    if not a.mitsuba_only:
        for kind, scene in (("mesh", obj), ("grid", grid)):
            for s in a.seeds:
                print(f"nonexp {kind}, seed {s} ...", flush=True)
                extra = (["--exp"] + shlex.split(a.grid_flags)) if kind == "grid" else []
                img, t = nonexp_render(nx, scene, view, s, a.spp, a.threads,
                                       os.path.join(out, f"nonexp_{kind}_{s}.exr"), extra)
                images[("nonexp", kind, s)] = img
                timing.setdefault(f"nonexp_{kind}", []).append(t)
    for key, ts in timing.items():
        best = min(t["wall_s"] for t in ts)
        entry = {"wall_s": [t["wall_s"] for t in ts], "best_wall_s": best, "samples_per_s": samples / best}
        # CPU seconds of the render (Mitsuba: this process during mi.render; nonexp: the whole
        # child process). On a loaded machine wall time overstates the work; CPU time does not.
        cpu = [t.get("cpu_s", t.get("process_cpu_s")) for t in ts]
        entry["cpu_s"] = cpu
        entry["samples_per_cpu_s"] = samples / min(cpu)
        fig.setdefault("timing", {})[key] = entry
    fig["load_average_after"] = os.getloadavg()
    s1, s2 = a.seeds
    mx = lambda r, k, s: images[(r, k, s)]
    fig["mitsuba_mesh_vs_grid_pixel_mse"] = float(((mx("mitsuba", "mesh", s1) - mx("mitsuba", "grid", s1)) ** 2).mean())
    renders = [mx("mitsuba", k, s) for k in ("mesh", "grid") for s in a.seeds]
    if not a.mitsuba_only:
        for kind in ("mesh", "grid"):
            fig[f"compare_{kind}"] = compare(mx("mitsuba", kind, s1), mx("mitsuba", kind, s2),
                                             mx("nonexp", kind, s1), mx("nonexp", kind, s2), a)
        fig["nonexp_mesh_vs_grid_pixel_mse"] = float(((mx("nonexp", "mesh", s1) - mx("nonexp", "grid", s1)) ** 2).mean())
        t = fig["timing"]
        fig["speedup_grid"] = t["nonexp_grid"]["samples_per_s"] / t["mitsuba_grid"]["samples_per_s"]
        fig["speedup_mesh"] = t["nonexp_mesh"]["samples_per_s"] / t["mitsuba_mesh"]["samples_per_s"]
        fig["speedup_grid_per_cpu_s"] = t["nonexp_grid"]["samples_per_cpu_s"] / t["mitsuba_grid"]["samples_per_cpu_s"]
        renders = [mx(r, k, s1) for k in ("mesh", "grid") for r in ("mitsuba", "nonexp")]
    gap = np.ones((h, 4, 3))
    write_png(os.path.join(out, "montage.png"), np.concatenate(sum([[r, gap] for r in renders], [])[:-1], 1))

    failures = report(fig, a)
    fig["failures"] = failures
    path = a.json or os.path.join(out, "summary.json")
    with open(path, "w") as f:
        json.dump(fig, f, indent=2, default=float)
    print(f"\nwrote {path} and {os.path.join(out, 'montage.png')}")
    if failures:
        print("FAILED: " + "; ".join(failures))
        return 1
    print("NOT VALIDATED: --mitsuba-only ran the Mitsuba half alone" if a.mitsuba_only else "all checks passed")
    return 0


def report(fig, a):
    failures = []
    cf = fig["closed_form"]
    ab, fu, lk = cf["absorption"], cf["furnace"], cf["lookups"]
    print("\nclosed forms (Mitsuba on the exported scene of an asymmetric 8^3 grid, 48x32)")
    print(f"  gridvolume lookups, every voxel centre : max |diff| sigma_t {lk['sigma_t']['max_abs_diff']:.3g}, albedo {lk['albedo']['max_abs_diff']:.3g}  {'ok' if lk['ok'] else 'FAIL'}")
    print(f"  absorption vs exact voxel walk          : mean {ab['mean_mitsuba']:.4f} vs {ab['mean_closed_form']:.4f}, max |z| {ab['max_abs_z']:.2f}, mean z^2 {ab['mean_z2']:.3f} (fov_axis x would give {ab['mean_z2_if_fov_axis_were_x']:.0f})  {'ok' if ab['ok'] else 'FAIL'}")
    print(f"  white furnace (0.5)                     : mean {fu['mean']:.4f} +- {fu['standard_error']:.4f}  {'ok' if fu['ok'] else 'FAIL'}")
    lk2 = fig["lookups"]
    print(f"  city-building export lookups            : max |diff| sigma_t {lk2['sigma_t']['max_abs_diff']:.3g}, albedo {lk2['albedo']['max_abs_diff']:.3g}  {'ok' if lk2['ok'] else 'FAIL'}")
    for name, c in (("lookups", lk), ("absorption", ab), ("furnace", fu), ("city-building lookups", lk2)):
        if not c["ok"]:
            failures.append(f"closed form: {name}")
    v = fig["view"]
    print(f"\ncity-building {fig['res']}, {fig['spp']} spp, grid {fig['grid_res']}^3 --isotropic, {fig['threads']} threads, seeds {fig['seeds']}")
    print(f"  camera --eye={flag(v['eye'])} --target={flag(v['target'])} --fov {v['fov']} (fov_axis {v['fov_axis']})")
    print(f"  load average before {fig['load_average_before'][0]:.2f}, after {fig['load_average_after'][0]:.2f} (2 cores)")
    if a.mitsuba_only:
        for k, t in fig["timing"].items():
            print(f"  {k:14s} {t['best_wall_s']:8.2f} s  {t['samples_per_s']:12.0f} samples/s  {t['samples_per_cpu_s']:12.0f} samples/CPU s")
        return failures
    print(f"\n  {'':22s}{'mean R':>8s}{'mean G':>8s}{'mean B':>8s}{'max|z|':>8s}{'pix MSE':>10s}{'noise':>10s}{'blk MSE':>10s}{'floor':>10s}{'ratio':>7s}")
    for kind in ("mesh", "grid"):
        c = fig[f"compare_{kind}"]
        for who in ("mitsuba", "nonexp"):
            m = c[f"mean_{who}"]
            label = f"{kind} {who}" + (" --exp" if who == "nonexp" and kind == "grid" else "")
            if who == "mitsuba":
                print(f"  {label:22s}{m[0]:8.4f}{m[1]:8.4f}{m[2]:8.4f}")
            else:
                print(f"  {label:22s}{m[0]:8.4f}{m[1]:8.4f}{m[2]:8.4f}{max(abs(z) for z in c['mean_z']):8.2f}"
                      f"{c['pixel_mse']:10.2e}{c['pixel_mse_noise_mitsuba']:10.2e}{c['block_mse']:10.2e}{c['block_mse_noise']:10.2e}{c['block_ratio']:7.2f}  {'ok' if c['ok'] else 'DIFFERS'}")
        if not c["ok"]:
            hint = (" -- nonexp render starts the rays leaving a scattering event one voxel further on, Mitsuba at"
                    " the event (render::mitsuba::RENDERER_DIFFERENCE); with that offset at 0 the two agree") if kind == "grid" else ""
            failures.append(f"{kind}: nonexp and Mitsuba differ beyond noise (block ratio {c['block_ratio']:.2f}, max |z| {max(abs(z) for z in c['mean_z']):.1f}){hint}")
    t = fig["timing"]
    print(f"\n  {'timing (render only)':22s}{'wall s':>10s}{'samples/s':>14s}{'CPU s':>10s}{'samples/CPU s':>15s}")
    for k in ("mitsuba_mesh", "nonexp_mesh", "mitsuba_grid", "nonexp_grid"):
        print(f"  {k:22s}{t[k]['best_wall_s']:10.3f}{t[k]['samples_per_s']:14.0f}{min(t[k]['cpu_s']):10.3f}{t[k]['samples_per_cpu_s']:15.0f}")
    ok = fig["speedup_grid"] >= a.min_speedup
    print(f"  speed-up on the grid: {fig['speedup_grid']:.1f}x in samples/s (target {a.min_speedup:g}x)  {'ok' if ok else 'FAIL'}; "
          f"{fig['speedup_grid_per_cpu_s']:.1f}x per CPU second; mesh {fig['speedup_mesh']:.1f}x")
    if not ok:
        failures.append(f"speed-up {fig['speedup_grid']:.1f}x below {a.min_speedup:g}x")
    print(f"  mesh vs grid pixel MSE (what the voxelization gets wrong): Mitsuba {fig['mitsuba_mesh_vs_grid_pixel_mse']:.2e}, nonexp {fig['nonexp_mesh_vs_grid_pixel_mse']:.2e}")
    return failures


if __name__ == "__main__":
    sys.exit(main())
