"""Make the ROSS fixtures: rotors saved by ROSS itself, and ROSS's own
results for them, which the Rust tests (tests/ross.rs) compare against.

    python3 -m venv /tmp/rossenv
    /tmp/rossenv/bin/pip install "ross-rotordynamics==2.3.*" "plotly<6"
    /tmp/rossenv/bin/python tests/ross/make_fixtures.py
    /tmp/rossenv/bin/python tests/ross/make_fixtures.py --check-exports target/release/samd-opt

Writes tests/ross/<name>.toml (or .json), saved by ROSS's Rotor.save, and
tests/ross/<name>.results.json with, per rotor:
- natural frequencies at several speeds: the lateral modes only (ROSS also
  has axial and torsional DOFs, which samd-opt drops), as wn, wd (rad/s)
  and the log decrement;
- critical speeds (rad/s) from ROSS's run_critical_speed, and the axial
  and torsional natural frequencies (which that search also returns);
- for lp_rotor_exported.toml, written by `samd-opt export-ross` from the
  paper's rotor, ROSS's results on it: the check that the export is right;
- unbalance response at a few speeds: the complex x and y amplitudes (m)
  at every disk node, for 10 um eccentricity on every disk, all in phase
  (what `samd-opt import-ross` assumes).
"""

import json
import sys
from pathlib import Path

import numpy as np
import ross as rs
from ross.materials import Material

HERE = Path(__file__).parent
ECCENTRICITY_M = 10e-6


def lateral_modes(rotor, speed, count=8, other=None):
    """ROSS's modes at `speed` whose shapes are lateral (x, y, alpha, beta);
    the frequencies of the others (axial, torsional) go to `other`."""
    modal = rotor.run_modal(speed=speed, num_modes=4 * count + 12)
    ndof = rotor.ndof
    out = []
    for k in range(len(modal.wn)):
        v = modal.evectors[:ndof, k]
        lateral = np.zeros(ndof, dtype=bool)
        for node in range(ndof // 6):
            lateral[6 * node + np.array([0, 1, 3, 4])] = True
        # point masses and other extra nodes: their x, y DOFs come last
        lateral[6 * (ndof // 6):] = True
        e = np.abs(v) ** 2
        if e.sum() == 0 or e[lateral].sum() / e.sum() < 0.999:
            if other is not None:
                other.append(float(modal.wn[k]))
            continue
        if modal.wn[k] < 1e-3:
            continue
        out.append(
            {
                "wn_rad_s": float(modal.wn[k]),
                "wd_rad_s": float(modal.wd[k]),
                "log_dec": float(modal.log_dec[k]),
            }
        )
    return out[:count]


def unbalance(rotor, speeds):
    disks = rotor.disk_elements
    nodes = [d.n for d in disks]
    mags = [d.m * ECCENTRICITY_M for d in disks]
    r = rotor.run_unbalance_response(nodes, mags, [0.0] * len(nodes), frequency=np.array(speeds))
    resp = r.forced_resp
    out = []
    for i, w in enumerate(speeds):
        per_node = {}
        for d in disks:
            x = resp[6 * d.n, i]
            y = resp[6 * d.n + 1, i]
            per_node[str(d.n)] = {
                "x_re": float(x.real), "x_im": float(x.imag),
                "y_re": float(y.real), "y_im": float(y.imag),
            }
        out.append({"speed_rad_s": float(w), "nodes": per_node})
    return out


def record(name, rotor, speeds, response_speeds, critical=True, ext="toml", save=True):
    path = HERE / f"{name}.{ext}"
    if save:
        rotor.save(path)
    # what ROSS loads back is what samd-opt reads: compute on the loaded rotor
    rotor = rs.Rotor.load(path)
    other = []
    lateral_modes(rotor, 0.0, other=other)
    results = {
        "ross_version": rs.__version__,
        # axial and torsional natural frequencies at rest: ROSS's critical
        # speed search finds these too; samd-opt's lateral model has none
        "non_lateral_wn_rad_s": other,
        "eccentricity_m": ECCENTRICITY_M,
        "modes": [{"speed_rad_s": float(s), "modes": lateral_modes(rotor, s)} for s in speeds],
        "unbalance": unbalance(rotor, response_speeds),
    }
    if critical:
        try:
            c = rotor.run_critical_speed(speed_range=(1.0, 2000.0), num_modes=24)
            results["critical_speeds_rad_s"] = [float(v) for v in c.wn()]
        except Exception as e:  # noqa: BLE001 - ROSS's root search can fail; record why
            results["critical_speeds_error"] = str(e)
    (HERE / f"{name}.results.json").write_text(json.dumps(results, indent=1) + "\n")
    print(name, [round(m["wd_rad_s"] / 2 / np.pi, 3) for m in results["modes"][0]["modes"]])


def tapered_rotor():
    steel = Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
    bronze = Material(name="Bronze", rho=8800, E=110e9, G_s=41e9)
    shaft = []
    # a stepped, tapered and hollow shaft: 12 elements, two of them tapered cones
    geometry = [
        (0.10, 0.0, 0.04, 0.0, 0.04),
        (0.10, 0.0, 0.04, 0.0, 0.05),
        (0.12, 0.0, 0.05, 0.0, 0.05),
        (0.12, 0.01, 0.06, 0.01, 0.06),
        (0.12, 0.01, 0.06, 0.02, 0.08),
        (0.15, 0.02, 0.08, 0.02, 0.08),
        (0.15, 0.02, 0.08, 0.02, 0.08),
        (0.12, 0.02, 0.08, 0.01, 0.06),
        (0.12, 0.01, 0.06, 0.01, 0.06),
        (0.12, 0.0, 0.05, 0.0, 0.05),
        (0.10, 0.0, 0.05, 0.0, 0.04),
        (0.10, 0.0, 0.04, 0.0, 0.04),
    ]
    for i, (L, idl, odl, idr, odr) in enumerate(geometry):
        shaft.append(
            rs.ShaftElement(
                L=L, idl=idl, odl=odl, idr=idr, odr=odr, n=i,
                material=bronze if i == 6 else steel,
                shear_effects=True, rotary_inertia=True, gyroscopic=True,
                shear_method_calc="hutchinson" if i == 3 else "cowper",
            )
        )
    disks = [
        rs.DiskElement(n=4, m=12.0, Id=0.06, Ip=0.11, tag="impeller"),
        rs.DiskElement(n=9, m=6.0, Id=0.02, Ip=0.035, tag="coupling"),
    ]
    bearings = [
        rs.BearingElement(n=1, kxx=3e7, kyy=5e7, kxy=2e6, kyx=-2e6, cxx=900, cyy=1200, tag="Bearing 0"),
        rs.BearingElement(n=11, kxx=4e7, kyy=4e7, cxx=1000, tag="Bearing 1"),
    ]
    return rs.Rotor(shaft, disks, bearings)


def linked_rotor():
    """Bearings on point masses (housings), the point masses on pedestals:
    samd-opt's supports. Saved as JSON."""
    steel = Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
    shaft = [
        rs.ShaftElement(L=0.2, idl=0.0, odl=0.05, n=i, material=steel)
        for i in range(8)
    ]
    disks = [rs.DiskElement(n=4, m=25.0, Id=0.15, Ip=0.28, tag="rotor disk")]
    bearings = [
        rs.BearingElement(n=0, n_link=9, kxx=2e7, kyy=2e7, cxx=500, tag="brg A"),
        rs.BearingElement(n=8, n_link=10, kxx=2e7, kyy=2e7, cxx=500, tag="brg B"),
        rs.BearingElement(n=9, kxx=5e6, kyy=8e6, kxy=1e5, kyx=-1e5, cxx=2000, cyy=2500, tag="pedestal A"),
        rs.BearingElement(n=10, kxx=6e6, kyy=6e6, cxx=1800, tag="pedestal B"),
    ]
    masses = [
        rs.PointMass(n=9, m=8.0, tag="housing A"),
        rs.PointMass(n=10, m=9.5, tag="housing B"),
    ]
    return rs.Rotor(shaft, disks, bearings, point_mass_elements=masses)


def speed_bearing_rotor():
    """Fluid-film-like bearings whose coefficients change with speed (8-point
    tables), cross-coupled, on a uniform shaft."""
    steel = Material(name="Steel", rho=7810, E=211e9, G_s=81.2e9)
    shaft = [rs.ShaftElement(L=0.15, idl=0.0, odl=0.06, n=i, material=steel) for i in range(10)]
    disks = [
        rs.DiskElement(n=3, m=15.0, Id=0.08, Ip=0.15, tag="stage 1"),
        rs.DiskElement(n=7, m=15.0, Id=0.08, Ip=0.15, tag="stage 2"),
    ]
    w = np.linspace(100.0, 1200.0, 8)
    kxx = 2e7 + 4e4 * w + 8.0 * w ** 2
    kyy = 2.5e7 + 3e4 * w + 1e1 * w ** 2
    kxy = 2e3 * w
    kyx = -1.5e3 * w
    cxx = 4e4 / np.sqrt(w)
    cyy = 5e4 / np.sqrt(w)
    bearings = [
        rs.BearingElement(n=1, kxx=kxx, kyy=kyy, kxy=kxy, kyx=kyx, cxx=cxx, cyy=cyy, frequency=w, tag="journal 1"),
        rs.BearingElement(n=9, kxx=kxx, kyy=kyy, kxy=kxy, kyx=kyx, cxx=cxx, cyy=cyy, frequency=w, tag="journal 2"),
    ]
    return rs.Rotor(shaft, disks, bearings)


def check_exports(binary):
    """ROSS loads samd-opt's export of each fixture and finds the same lateral
    natural frequencies as on the rotor it saved (printed, not recorded)."""
    import subprocess
    import tempfile
    for src in sorted(HERE.glob("*.toml")) + sorted(HERE.glob("*.json")):
        name = src.name.split(".")[0]
        if src.name.endswith(".results.json") or name == "lp_rotor_exported":
            continue
        out = Path(tempfile.mkdtemp()) / f"{name}.toml"
        subprocess.run([binary, "export-ross", str(src), "--out", str(out), "--quiet"], check=True)
        res = json.loads((HERE / f"{name}.results.json").read_text())
        rotor = rs.Rotor.load(out)
        worst = 0.0
        for at in res["modes"]:
            m = rotor.run_modal(speed=at["speed_rad_s"], num_modes=44)
            for mode in at["modes"]:
                worst = max(worst, float(np.min(np.abs(m.wd / mode["wd_rad_s"] - 1.0))))
        print(f"{name}: ROSS on samd-opt's export against ROSS on its own file: {worst:.2e}")


def main():
    only = sys.argv[1:]
    if only and only[0] == "--check-exports":
        # e.g. --check-exports target/release/samd-opt
        return check_exports(only[1])
    def want(name):
        return not only or name in only
    if want("rotor_example"):
        record("rotor_example", rs.rotor_example(), [0.0, 200.0, 500.0], [50.0, 95.0, 300.0])
    if want("compressor_example"):
        record("compressor_example", rs.compressor_example(), [418.88, 700.0, 1000.0], [450.0, 800.0, 1100.0], critical=False)
    if want("rotor_example_with_damping"):
        record("rotor_example_with_damping", rs.rotor_example_with_damping(), [0.0, 300.0], [100.0, 400.0], critical=False)
    if want("tapered"):
        record("tapered", tapered_rotor(), [0.0, 300.0, 800.0], [200.0, 600.0, 1200.0])
    if want("linked_supports"):
        record("linked_supports", linked_rotor(), [0.0, 400.0], [150.0, 500.0], ext="json")
    if want("lp_rotor_exported"):
        # written by samd-opt, read by ROSS: the export's check. Make it first with
        # cargo run --release -- export-ross problems/lp_rotor.toml --without-dampers --out tests/ross/lp_rotor_exported.toml
        record("lp_rotor_exported", None, [0.0, 290.0, 420.0], [280.0, 300.0, 380.0], save=False)
    if want("speed_bearings"):
        record("speed_bearings", speed_bearing_rotor(), [150.0, 500.0, 1000.0], [200.0, 600.0, 1100.0], critical=False)


if __name__ == "__main__":
    sys.exit(main())
