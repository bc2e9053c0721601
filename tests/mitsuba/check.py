"""Cross-checks drape's renders of a scene against Mitsuba 3 rendering the same scene.

usage: check.py DIR [--report-only] [--converged N --budget DEG]

DIR is what `drape export mitsuba ... --reference` wrote: scene.xml, mesh.ply,
normalmap.exr, check.json, and drape's renders in DIR/drape/. The check:

1. normals: Mitsuba's shading normals (aov integrator, sh_normal) against drape's
   `--aov normal` of exactly what was exported (baked map, Mitsuba's frames), CPU and GPU;
2. radiance: Phong exactly in Mitsuba — a Python Phong BSDF nested in the scene's
   `normalmap`, evaluated toward each directional light by a small integrator (Phong has no
   shadows, so no shadow ray; one deterministic sample at each pixel centre), plus the
   ambient term ka * Ia * Od added analytically — against drape's linear EXRs;
3. prints RMSE, max, 99.9th percentile and the fraction over tolerance, writes heat maps
   of the differences (DIR/heat_*.png) and DIR/check_report.json, and exits 1 when a
   tolerance is exceeded (2 on bad usage).

Compared pixels: covered in both renders together with their whole 3x3 neighbourhood
(silhouette pixels, whose coverage depends on sub-pixel geometry, are excluded). Nothing
is compared where drape sees the surface from behind (it shades both sides, mirroring the
normal; the Mitsuba scene's BSDF is one-sided, as `twosided` would hide the bump-mapped
normal from the AOV).
Radiance is not compared where a light is above the bump-mapped normal's horizon but
below the interpolated normal's: Phong lights such a point, Mitsuba's `normalmap` does not
(it requires the light above both). Pixels whose centre lies within 1e-3 (barycentric) of
a triangle edge are excluded too: Mitsuba's frames are per triangle, so the normal jumps
across every edge, and which triangle a ray exactly on an edge hits (or a rasteriser's
sub-pixel precision hands such a pixel to) is arbitrary.
drape/masks.exr marks all three sets; their sizes are reported.

With `--converged N` (issue 30) Mitsuba renders what a quality level claims to
approximate instead of the pixel centre: the pixel's box-filtered average over N x N
stratified samples (the scene's sampler, unjittered: the same grid drape's N x N uses, far
denser), and again over N/2 x N/2; a third of the angle between the two estimates the N x N
average's own error (a stratified average of a smooth field errs as 1/N²), printed, which
must be under a fifth of `--budget`. drape's normals must then be within `--budget` degrees
at the 99.9th percentile; radiance is reported beside them, not gated (a budget is in
degrees of normal).
Reports (not gates): drape's per-sample layer composition against its own baked map, and
drape's default frames (MikkTSpace on meshes, analytic on DEMs) against Mitsuba.
"""

import json
import os
import sys
import time

import drjit as dr
import mitsuba as mi
import numpy as np

# at pixel centres (`--quality fixed`): issue 30's bounds; the GPU's radiance rounds its
# own way (lavapipe: RMSE 1.9e-5 to 4.8e-5 where the CPU measures 3.4e-7 to 4.1e-6)
NORMAL_P999_DEG = 0.01
RADIANCE_RMSE = {"cpu": 1e-5, "gpu": 1e-4}
RADIANCE_P999 = 1.0 / 255.0


def pick_variant() -> str:
    for v in ("llvm_ad_rgb", "scalar_rgb"):
        try:
            mi.set_variant(v)
            return v
        except (ImportError, AttributeError):
            continue
    raise SystemExit("no usable Mitsuba variant")


VARIANT = pick_variant()


class DrapePhong(mi.BSDF):
    """drape's BRDF as it shades it (src/shade/lanes.rs), times 1/pi so that a `directional`
    emitter of irradiance pi * Ip gives Ip * (kd Od cos(theta) + specular), in the
    (normal-mapped) shading frame. Phong: specular ks Os cos^n(alpha), the reflection of the
    light about the normal against the view direction. Cook-Torrance: ks pi F D G /
    (4 N.V) cos(theta): Beckmann D of roughness m, the V-cavity G, Schlick's F with F0 = Os.
    Every parameter is a texture (a constant, or drape's data: ka, kd, ks in `abc`, n or m
    in `fourth`, Os in `os`, Od in `od`)."""

    def __init__(self, props):
        mi.BSDF.__init__(self, props)
        self.od = props["od"]
        self.abc = props["abc"]
        self.fourth = props["fourth"]
        self.os = props["os"]
        self.cook_torrance = props["model"] == "cook_torrance"
        flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide
        self.m_components = [flags]
        self.m_flags = flags

    def _value(self, si, wo):
        cos_l = mi.Frame3f.cos_theta(wo)
        abc = self.abc.eval(si)
        kd, ks = abc.y, abc.z
        x = self.fourth.eval(si).x
        os_ = self.os.eval(si)
        diffuse = kd * self.od.eval(si) * cos_l
        if self.cook_torrance:
            cos_v = mi.Frame3f.cos_theta(si.wi)
            h = dr.normalize(wo + si.wi)
            ndh = dr.maximum(mi.Frame3f.cos_theta(h), 1e-6)
            vdh = dr.maximum(dr.dot(si.wi, h), 1e-6)
            m2 = dr.maximum(x * x, 1e-8)
            c2 = ndh * ndh
            d = dr.exp((c2 - 1.0) / (m2 * c2)) / (dr.pi * m2 * c2 * c2)
            g = dr.minimum(dr.minimum(2.0 * ndh * cos_v / vdh, 2.0 * ndh * cos_l / vdh), 1.0)
            f = os_ + (1.0 - os_) * dr.power(1.0 - vdh, 5.0)
            spec = dr.select(cos_v > 0.0, ks * dr.pi * f * (d * g / (4.0 * dr.maximum(cos_v, 1e-12))), 0.0)
        else:
            r = mi.Vector3f(-wo.x, -wo.y, wo.z)
            rdv = dr.maximum(dr.dot(r, si.wi), 0.0)
            spec = ks * os_ * dr.power(rdv, x)
        val = (diffuse + spec) * dr.inv_pi
        return dr.select(cos_l > 0.0, val, 0.0)

    def eval(self, ctx, si, wo, active=True):
        return dr.select(active, self._value(si, wo), 0.0)

    def pdf(self, ctx, si, wo, active=True):
        return dr.select(active, mi.warp.square_to_cosine_hemisphere_pdf(wo), 0.0)

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

    def sample(self, ctx, si, sample1, sample2, active=True):
        bs = mi.BSDFSample3f()
        bs.wo = mi.warp.square_to_cosine_hemisphere(sample2)
        bs.pdf = mi.warp.square_to_cosine_hemisphere_pdf(bs.wo)
        bs.eta = 1.0
        bs.sampled_type = mi.UInt32(+mi.BSDFFlags.DiffuseReflection)
        bs.sampled_component = 0
        value = self._value(si, bs.wo) / dr.maximum(bs.pdf, 1e-12)
        return bs, dr.select(active & (bs.pdf > 0.0), value, 0.0)

    def traverse(self, callback):
        pass

    def to_string(self):
        return "DrapePhong[]"


class PhongDirect(mi.SamplingIntegrator):
    """Direct light from each directional light without a shadow ray, plus ka * Ia * Od."""

    def __init__(self, props):
        mi.SamplingIntegrator.__init__(self, props)
        self.lights = []
        self.ambient = mi.Color3f(0.0)
        self.od = None

    def setup(self, lights, ambient, od_texture, abc_texture):
        self.lights = [(mi.Vector3f(l["direction_to_light"]), mi.Color3f(l["irradiance"])) for l in lights]
        self.ambient = mi.Color3f(ambient)
        self.od = od_texture
        self.abc = abc_texture

    def sample(self, scene, sampler, ray, medium=None, active=True):
        si = scene.ray_intersect(ray, active)
        valid = si.is_valid()
        if isinstance(valid, bool) and not valid:  # scalar variants: no BSDF on a miss
            return mi.Color3f(0.0), False, []
        bsdf = si.bsdf(ray)
        ctx = mi.BSDFContext()
        result = self.ambient * self.abc.eval(si).x * self.od.eval(si)
        for d, e in self.lights:
            result += bsdf.eval(ctx, si, si.to_local(d), valid) * e
        return dr.select(valid, result, 0.0), valid, []

    def aov_names(self):
        return []

    def to_string(self):
        return "PhongDirect[]"


mi.register_bsdf("drape_phong", lambda props: DrapePhong(props))
mi.register_integrator("drape_phong_direct", lambda props: PhongDirect(props))


class ColorMapped(mi.Texture):
    """drape's data-driven colour exactly: the data t interpolated bilinearly, then the
    colour map's table (clamped, linear between entries), times `scale`; Od where t is
    NaN (no data). Baked colours interpolated by a bitmap differ wherever the map bends
    between texels."""

    def __init__(self, props):
        mi.Texture.__init__(self, props)
        self.data = props["data"]
        self.scale = props["scale"]

    def setup(self, lut, no_data):
        self.lut = lut
        self.no_data = mi.Color3f(no_data)
        self.lut_r = mi.Float([c[0] for c in lut])
        self.lut_g = mi.Float([c[1] for c in lut])
        self.lut_b = mi.Float([c[2] for c in lut])
        return self

    def eval(self, si, active=True):
        # (t x valid, valid) bilinear, divided: drape's lookup over the texels with data
        d = self.data.eval(si, active)
        t = dr.select(d.y > 1e-6, d.x / dr.maximum(d.y, 1e-6), dr.nan)
        n = len(self.lut)
        x = dr.clip(t, 0.0, 1.0) * (n - 1)
        i = dr.minimum(mi.UInt32(dr.floor(x)), n - 2)
        f = x - mi.Float(i)
        ch = lambda lut: dr.lerp(dr.gather(mi.Float, lut, i), dr.gather(mi.Float, lut, i + 1), f)
        c = mi.Color3f(ch(self.lut_r), ch(self.lut_g), ch(self.lut_b))
        return dr.select(dr.isnan(t), self.no_data, c) * self.scale

    def traverse(self, callback):
        pass

    def to_string(self):
        return "ColorMapped[]"


mi.register_texture("drape_colormapped", lambda props: ColorMapped(props))


def texture(dirpath, info, name, constant_value):
    """Od: drape's data-driven colour exactly (see ColorMapped), or the constant."""
    if info.get("color"):
        col = info["color"]
        data = mi.load_dict({"type": "bitmap", "filename": os.path.join(dirpath, col["data"]),
                             "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"})
        t = mi.load_dict({"type": "drape_colormapped", "data": data, "scale": 1.0})
        return t.setup(col["lut"], col["no_data_od"])
    return constant(constant_value)


class Renormalised(mi.Texture):
    """Per channel bilinear(value x valid) / bilinear(valid), the constant where no texel
    around has data: drape's Shading::material_at over the texels with data."""

    def __init__(self, props):
        mi.Texture.__init__(self, props)

    def setup(self, num, den, fallback, channels):
        self.num, self.den, self.fallback, self.channels = num, den, mi.Color3f(fallback), channels
        return self

    def eval(self, si, active=True):
        a, b = self.num.eval(si, active), self.den.eval(si, active)
        if self.channels == "xy":  # value in x, validity in y
            v = dr.select(b.y > 1e-6, a.x / dr.maximum(b.y, 1e-6), self.fallback.x)
            return mi.Color3f(v, v, v)
        return mi.Color3f(*[dr.select(b[k] > 1e-6, a[k] / dr.maximum(b[k], 1e-6), self.fallback[k]) for k in range(3)])

    def traverse(self, callback):
        pass

    def to_string(self):
        return "Renormalised[]"


mi.register_texture("drape_renormalised", lambda props: Renormalised(props))


class Constant(mi.Texture):
    """A constant colour of any magnitude (Mitsuba's `rgb` texture checks reflectances)."""

    def __init__(self, props):
        mi.Texture.__init__(self, props)

    def setup(self, value):
        self.value = mi.Color3f(value)
        return self

    def eval(self, si, active=True):
        return dr.select(active, self.value, mi.Color3f(0.0))

    def traverse(self, callback):
        pass

    def to_string(self):
        return "Constant[]"


mi.register_texture("drape_constant", lambda props: Constant(props))


def constant(value):
    return mi.load_dict({"type": "drape_constant"}).setup(value)


def read_exr(path):
    return np.array(mi.Bitmap(path), dtype=np.float64)


def interior(mask):
    """Pixels whose whole 3x3 neighbourhood is in `mask`."""
    m = mask.copy()
    h, w = mask.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shifted = np.zeros_like(mask)
            ys, yd = slice(max(dy, 0), h + min(dy, 0)), slice(max(-dy, 0), h + min(-dy, 0))
            xs, xd = slice(max(dx, 0), w + min(dx, 0)), slice(max(-dx, 0), w + min(-dx, 0))
            shifted[yd, xd] = mask[ys, xs]
            m &= shifted
    return m


def angles_deg(a, b):
    a = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-30)
    b = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-30)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.degrees(np.arctan2(cross, np.sum(a * b, axis=-1)))


def heat_map(diff, scale, path):
    """Black = 0, red at `scale`, yellow at 2x, white at 4x and above."""
    t = np.clip(diff / scale, 0.0, 4.0)
    rgb = np.stack([np.clip(t, 0, 1), np.clip(t - 1, 0, 1), np.clip((t - 2) / 2, 0, 1)], axis=-1)
    mi.Bitmap((rgb * 255).round().astype(np.uint8), mi.Bitmap.PixelFormat.RGB).write(path)


def stats_normals(ang):
    return {"pixels": int(ang.size), "mean_deg": float(ang.mean()), "p999_deg": float(np.percentile(ang, 99.9)),
            "max_deg": float(ang.max())}


def stats_radiance(diff, tol):
    return {"pixels": int(diff.shape[0]), "rmse": float(np.sqrt(np.mean(diff ** 2))), "max": float(diff.max()),
            "p999": float(np.percentile(diff.max(axis=-1), 99.9)),
            "over_tolerance": float(np.mean(diff.max(axis=-1) > tol))}


def main() -> int:
    argv = sys.argv[1:]
    report_only = "--report-only" in argv
    converged, budget = 0, NORMAL_P999_DEG
    for flag in ("--converged", "--budget"):
        if flag in argv:
            k = argv.index(flag)
            if k + 1 >= len(argv):
                print(__doc__, file=sys.stderr)
                return 2
            value = argv.pop(k + 1)
            argv.pop(k)
            if flag == "--converged":
                converged = int(value)
            else:
                budget = float(value)
    args = [a for a in argv if not a.startswith("--")]
    if len(args) != 1 or converged == 1 or converged < 0:
        print(__doc__, file=sys.stderr)
        return 2
    d = args[0]
    info = json.load(open(os.path.join(d, "check.json")))
    ref = os.path.join(d, "drape")
    scene = mi.load_file(os.path.join(d, "scene.xml"))
    report = {"scene": info["scene"], "variant": VARIANT, "size": [info["width"], info["height"]]}
    spp = converged * converged if converged else 1
    report["mitsuba_samples_per_pixel"] = spp

    # 1. shading normals
    aov = mi.load_dict({"type": "aov", "aovs": "nn:sh_normal"})
    t = time.perf_counter()
    mi_n = np.array(mi.render(scene, integrator=aov, spp=spp), dtype=np.float64)[..., :3]
    report["mitsuba_normals_s"] = time.perf_counter() - t
    # a converged average of unit normals is shorter than one where they spread
    mi_hit = np.linalg.norm(mi_n, axis=-1) > (0.1 if converged else 0.5)
    own_error = None
    if converged:
        half = (converged // 2) ** 2
        coarse = np.array(mi.render(scene, integrator=aov, spp=half), dtype=np.float64)[..., :3]
        # per pixel, NaN where either misses
        own_error = np.where(mi_hit & (np.linalg.norm(coarse, axis=-1) > 0.1), angles_deg(mi_n, coarse) / 3.0, np.nan)

    # 2. Phong radiance: the same mesh, camera and normal map, with the Phong BSDF inside
    od_tex = texture(d, info, "od", info["phong"]["od"])
    bitmap = lambda name: mi.load_dict({"type": "bitmap", "filename": os.path.join(d, name),
                                        "raw": True, "filter_type": "bilinear", "wrap_mode": "clamp"})
    ph = info["phong"]
    brdf = info.get("brdf") or {"model": "phong"}
    mt = info.get("material_textures")
    x = brdf.get("roughness") if brdf["model"] == "cook_torrance" else ph["n"]
    if mt:
        renorm = lambda: mi.load_dict({"type": "drape_renormalised"})
        abc_tex = renorm().setup(bitmap(mt["abc"]), bitmap(mt["abc_valid"]), [ph["ka"], ph["kd"], ph["ks"]], "xyz")
        fourth = bitmap(mt["fourth"])
        fourth_tex = renorm().setup(fourth, fourth, [float(x)] * 3, "xy")
    else:
        abc_tex = constant([ph["ka"], ph["kd"], ph["ks"]])
        fourth_tex = constant([float(x)] * 3)
    sc = info.get("specular_color")
    if sc:
        os_tex = mi.load_dict({"type": "drape_colormapped", "data": bitmap(sc["data"]), "scale": 1.0}).setup(
            sc["lut"], sc["no_data_os"])
    else:
        os_tex = constant(ph["os"])
    nm = {"type": "bitmap", "filename": os.path.join(d, "normalmap.exr"), "raw": True,
          "filter_type": "bilinear", "wrap_mode": "clamp"}
    phong_scene = mi.load_dict({
        "type": "scene",
        "sensor": scene.sensors()[0],
        "surface": {"type": "ply", "filename": os.path.join(d, "mesh.ply"), "face_normals": False,
                    "bsdf": {"type": "normalmap", "normalmap": nm, "use_shadowing_function": False,
                             "flip_invalid_normals": False,
                             "bsdf": {"type": "drape_phong", "od": od_tex, "abc": abc_tex, "fourth": fourth_tex,
                                      "os": os_tex, "model": brdf["model"]}}},
    })
    integrator = mi.load_dict({"type": "drape_phong_direct"})
    integrator.setup(info["lights"], info["ambient"], od_tex, abc_tex)
    times = []
    for _ in range(2 if converged else 3):  # the first includes compiling the kernels
        t = time.perf_counter()
        mi_l = np.array(mi.render(phong_scene, integrator=integrator, spp=spp), dtype=np.float64)[..., :3]
        times.append(time.perf_counter() - t)
    report["mitsuba_radiance_s"] = {"first": times[0], "median_of_next": float(np.median(times[1:]))}

    masks = read_exr(os.path.join(ref, "masks.exr"))
    back, edge, horizon = masks[..., 0] > 0.5, masks[..., 1] > 0.5, masks[..., 2] > 0.5
    report["back_facing_pixels"] = int(back.sum())
    report["near_edge_pixels"] = int(edge.sum())
    report["horizon_pixels"] = int(horizon.sum())
    mi.Bitmap(mi_n.astype(np.float32)).write(os.path.join(d, "mitsuba_normal.exr"))
    mi.Bitmap(mi_l.astype(np.float32)).write(os.path.join(d, "mitsuba_radiance.exr"))
    failures = []
    heat = {}
    if own_error is not None:
        # where the normals are compared (silhouettes are coverage, not normals)
        own = own_error[interior(mi_hit) & ~edge & ~back & np.isfinite(own_error)]
        report["mitsuba_own_error_deg"] = {"p999": float(np.percentile(own, 99.9)), "max": float(own.max())}
        if report["mitsuba_own_error_deg"]["p999"] > budget / 5:
            failures.append(f"Mitsuba at {converged} x {converged} is not converged: its own error p99.9 "
                            f"{report['mitsuba_own_error_deg']['p999']:.4f} deg > {budget / 5:.4f} (a fifth of the budget)")
    for backend in ("cpu", "gpu"):
        npath = os.path.join(ref, f"baked_{backend}_normal.exr")
        if not os.path.exists(npath):
            report[backend] = "missing (no GPU adapter when exporting)"
            if backend == "gpu" and os.environ.get("DRAPE_REQUIRE_GPU") == "1":
                failures.append("gpu: no GPU reference render, and DRAPE_REQUIRE_GPU=1")
            continue
        dn = read_exr(npath)
        dl = read_exr(os.path.join(ref, f"baked_{backend}_radiance.exr"))
        mask = interior(mi_hit & (dn[..., 3] > 0.999) & (dl[..., 3] > 0.999))
        mask &= ~edge
        nmask = mask & ~back
        ang = angles_deg(dn[..., :3][nmask], mi_n[nmask])
        sn = stats_normals(ang)
        mask &= ~horizon & ~back
        diff = np.abs(dl[..., :3][mask] / dl[..., 3:4][mask] - mi_l[mask])
        sr = stats_radiance(diff, RADIANCE_P999)
        sn["silhouette_excluded"] = int((mi_hit | (dn[..., 3] > 0)).sum() - mask.sum())
        report[backend] = {"normals": sn, "radiance": sr}
        full = np.zeros(mask.shape)
        full[mask] = diff.max(axis=-1)
        heat[backend] = full
        heat_map(full, RADIANCE_P999, os.path.join(d, f"heat_radiance_{backend}.png"))
        fa = np.zeros(mask.shape)
        fa[nmask] = ang
        heat_map(fa, NORMAL_P999_DEG, os.path.join(d, f"heat_normals_{backend}.png"))
        if sn["p999_deg"] > budget:
            failures.append(f"{backend}: normals p99.9 {sn['p999_deg']:.4f} deg > {budget}")
        if converged:
            continue  # radiance is reported beside the normals' budget, not gated
        if sr["rmse"] > RADIANCE_RMSE[backend]:
            failures.append(f"{backend}: radiance RMSE {sr['rmse']:.2e} > {RADIANCE_RMSE[backend]:.0e}")
        if sr["p999"] > RADIANCE_P999:
            failures.append(f"{backend}: radiance p99.9 {sr['p999']:.2e} > 1/255")

    # reports: per-sample composition vs the baked map (drape vs drape), default frames vs Mitsuba
    base_n = read_exr(os.path.join(ref, "baked_cpu_normal.exr"))
    base_l = read_exr(os.path.join(ref, "baked_cpu_radiance.exr"))
    for name, against, against_l, hit in (("per_sample_vs_baked", base_n, base_l, base_n[..., 3] > 0.999),
                                          ("default_frames_vs_mitsuba", mi_n, mi_l, mi_hit)):
        stem = "per_sample" if name.startswith("per_sample") else "default_frames"
        npath = os.path.join(ref, f"{stem}_normal.exr")
        if not os.path.exists(npath):
            continue
        n2 = read_exr(npath)
        l2 = read_exr(os.path.join(ref, f"{stem}_radiance.exr"))
        mask = interior(hit & (n2[..., 3] > 0.999))
        nmask = mask & ~back if name.endswith("mitsuba") else mask
        ang = angles_deg(n2[..., :3][nmask], against[..., :3][nmask])
        if name.endswith("mitsuba"):
            mask &= ~horizon & ~back
        l2c = l2[..., :3][mask] / l2[..., 3:4][mask]
        al = against_l[..., :3][mask] if against_l.shape[-1] == 3 else against_l[..., :3][mask] / against_l[..., 3:4][mask]
        report[name] = {"normals": stats_normals(ang), "radiance": stats_radiance(np.abs(l2c - al), RADIANCE_P999)}

    report["failures"] = failures
    with open(os.path.join(d, "check_report.json"), "w") as f:
        json.dump(report, f, indent=2)
    print(f"scene {info['scene']} ({info['width']} x {info['height']}), Mitsuba {mi.__version__} {VARIANT}, "
          + (f"{converged} x {converged} stratified samples a pixel (box filter)" if converged else "pixel centres"))
    if own_error is not None:
        print(f"  Mitsuba's own error (its {converged} x {converged} against {converged // 2} x {converged // 2}, / 3): "
              f"p99.9 {report['mitsuba_own_error_deg']['p999']:.4f} max {report['mitsuba_own_error_deg']['max']:.4f} deg")
    print(f"  Mitsuba: normals {report['mitsuba_normals_s']:.2f} s; radiance {times[0]:.2f} s first, "
          f"{report['mitsuba_radiance_s']['median_of_next']:.3f} s after; excluded: {report['back_facing_pixels']} "
          f"back-facing, {report['horizon_pixels']} below the unperturbed horizon (radiance), "
          f"{report['near_edge_pixels']} near an edge")
    for key in ("cpu", "gpu", "per_sample_vs_baked", "default_frames_vs_mitsuba"):
        r = report.get(key)
        if not isinstance(r, dict):
            if r:
                print(f"  {key}: {r}")
            continue
        n, l = r["normals"], r["radiance"]
        print(f"  {key:<26} normals: mean {n['mean_deg']:.4f} p99.9 {n['p999_deg']:.4f} max {n['max_deg']:.4f} deg "
              f"({n['pixels']} px); radiance: RMSE {l['rmse']:.2e} p99.9 {l['p999']:.2e} max {l['max']:.2e} "
              f"over 1/255 {100 * l['over_tolerance']:.3f} %")
    for f in failures:
        print(f"FAIL {f}")
    if not failures and converged:
        print(f"  ok: normals p99.9 <= {budget} deg of converged Mitsuba (radiance reported)")
    elif not failures:
        print(f"  ok: normals p99.9 <= {budget} deg, radiance RMSE <= {RADIANCE_RMSE['cpu']:.0e} (CPU), "
              f"{RADIANCE_RMSE['gpu']:.0e} (GPU) and p99.9 <= 1/255")
    return 1 if failures and not report_only else 0


if __name__ == "__main__":
    sys.exit(main())
