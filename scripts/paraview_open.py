"""Open a kneebench run in ParaView and check what ParaView reads.

Usage (ParaView's Python; Debian's ParaView needs an X display: under xvfb-run or
with DISPLAY set to an Xvfb of one's own, as tests/state/test_paraview.sh does;
-noreset, or pvbatch aborts now and then with "bad X server connection"):
    xvfb-run -a -s "-screen 0 1280x1024x24 -noreset" \
        pvbatch scripts/paraview_open.py RUN_DIR [--png FILE | --no-png] [--expect-volume]
(pvpython works the same way).

RUN_DIR is a cycle's run directory (state.h5, state.xdmf, state-xdmf2.xmf,
timeseries.csv). The script opens state-xdmf2.xmf with the legacy "XDMF Reader"
and state.xdmf with both Xdmf3 readers and checks, at the first, middle, last and
peak-pressure time step:
  - the time steps: one per snapshot, each equal to a time_s of timeseries.csv,
    the first and the last step of the run among them;
  - the blocks: femur, insert_contact, insert, patella_contact, patella (those
    that exist), with --expect-volume (deformable runs) insert_volume, and tray
    when the design has a tray mesh (static), in that order, declared so in both files; in ParaView top-level blocks NAMED so
    at every time with the XDMF Reader and Xdmf3ReaderT (a name that changes
    with time, such as "femur[5]", fails), and
    ExtractBlock(Selectors=['/Root/insert_contact']) gives that block's cells at
    every checked time; with Xdmf3ReaderS (which flattens every layout into the
    unnamed pieces of one block) the pieces in that order; the same cell counts
    in all three;
  - the pressure: at the snapshot with the highest peak pressure, the largest
    pressure_MPa of insert_contact equals max(p_max_medial_MPa,
    p_max_lateral_MPa) of that step in timeseries.csv (float32, relative 1e-6;
    in a deformable run the peak comes from the finite-element contact nodes,
    so the per-triangle field may only be lower), and every value of the
    array equals that step's row of /fields/insert_pressure as h5dump prints
    it (when h5dump is installed);
  - deformable runs: insert_volume holds hexahedra with the cell arrays
    von_mises_MPa and eqps and the point array displacement_mm;
then writes a PNG of the insert (insert_contact and insert, selected by name in
Xdmf3ReaderT) coloured by pressure at that snapshot (default
RUN_DIR/insert_pressure.png) and checks that the picture shows the colour map;
--no-png leaves the picture out (no X display needed).
Exit status: 0 all checks pass, 1 a check failed (each failure is printed),
2 bad usage or missing files.
"""
import csv
import math
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

from paraview.simple import (ColorBy, CreateView, Delete, ExtractBlock, GetColorTransferFunction,
                             GetScalarBar, SaveScreenshot, Show, XDMFReader, Xdmf3ReaderS, Xdmf3ReaderT,
                             servermanager)

BODY_ORDER = ["femur", "insert_contact", "insert", "patella_contact", "patella", "insert_volume", "tray"]
failures = []


def check(ok, what):
    print("%s: %s" % ("ok" if ok else "FAILED", what))
    if not ok:
        failures.append(what)
    return ok


def usage(msg):
    sys.stderr.write("paraview_open.py: %s\n%s" % (msg, __doc__))
    sys.exit(2)


def read_timeseries(path):
    """The rows of timeseries.csv (after its # comment line) as dicts of floats."""
    with open(path, newline="") as f:
        lines = [l for l in f if not l.startswith("#")]
    rows = []
    for r in csv.DictReader(lines):
        rows.append({k: float(v) if re.match(r"^-?[0-9.eE+-]+$|^nan$", v or "") else v for k, v in r.items()})
    return rows


def blocks_of(data):
    """(name, dataset) for each top-level block, None for an unnamed one; for a
    partitioned block (Xdmf3ReaderS) its pieces, unnamed."""
    out = []
    for i in range(data.GetNumberOfBlocks()):
        b = data.GetBlock(i)
        name = data.GetMetaData(i).Get(data.NAME()) if data.HasMetaData(i) else None
        if b is not None and b.IsA("vtkMultiPieceDataSet"):
            out += [(None, b.GetPiece(k)) for k in range(b.GetNumberOfPieces())]
        else:
            out.append((name, b))
    return out


def declared_blocks(xdmf3, xdmf2):
    """The block names state.xdmf declares (its snapshots' grids, which must
    be the same in every snapshot) and those state-xdmf2.xmf declares (its
    temporal collections)."""
    snaps = []
    for temporal in ET.parse(xdmf3).getroot().find("Domain").findall("Grid"):
        for snap in temporal.findall("Grid"):
            snaps.append([g.get("Name") for g in snap.findall("Grid")])
    check(len(snaps) >= 2 and all(s == snaps[0] for s in snaps),
          "state.xdmf: %d snapshots, each with the grids %s" % (len(snaps), snaps[0] if snaps else None))
    legacy = [g.get("Name") for g in ET.parse(xdmf2).getroot().find("Domain").findall("Grid")]
    return snaps[0] if snaps else [], legacy


def h5_row(h5, dataset, row, n):
    """Row `row` (n values) of a 2-D dataset as h5dump prints it, or None
    without h5dump."""
    if not shutil.which("h5dump"):
        return None
    out = subprocess.run(["h5dump", "-m", "%.9g", "-d", dataset, "-s", "%d,0" % row, "-c", "1,%d" % n, "-w", "0",
                          "-y", h5],
                         capture_output=True, text=True, check=True).stdout
    body = out[out.index("DATA {") + len("DATA {"):]
    body = body[:body.index("}")]
    return [float(v) for v in re.findall(r"[-+0-9.eEnaNinf]+", body.replace(",", " ")) if v.strip()]


def cell_array(ds, name):
    a = ds.GetCellData().GetArray(name)
    return [a.GetValue(k) for k in range(a.GetNumberOfTuples())] if a else None


def cell_array_max(ds, name):
    a = ds.GetCellData().GetArray(name)
    return max(a.GetValue(k) for k in range(a.GetNumberOfTuples())) if a else None


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    expect_volume = "--expect-volume" in argv
    picture = "--no-png" not in argv
    png = None
    if "--png" in argv:
        k = argv.index("--png")
        if k + 1 >= len(argv):
            usage("--png needs a file name")
        png = argv[k + 1]
        args.remove(png)
    if len(args) != 1:
        usage("expected one run directory")
    run = os.path.abspath(args[0])
    xdmf3, xdmf2, ts_path = (os.path.join(run, f) for f in ("state.xdmf", "state-xdmf2.xmf", "timeseries.csv"))
    for f in (xdmf3, xdmf2, ts_path, os.path.join(run, "state.h5")):
        if not os.path.isfile(f):
            usage("%s: missing" % f)
    png = png or os.path.join(run, "insert_pressure.png")

    rows = read_timeseries(ts_path)
    times = [r["time_s"] for r in rows]
    # the blocks the files declare, in file order, must follow BODY_ORDER
    declared, declared2 = declared_blocks(xdmf3, xdmf2)
    expected = [b for b in BODY_ORDER if b in declared]
    check(declared == expected, "state.xdmf declares the blocks %s in the order %s" % (declared, BODY_ORDER))
    check(declared2 == declared, "state-xdmf2.xmf declares the same blocks %s" % declared2)
    check(("insert_volume" in declared) == expect_volume,
          "insert_volume block %s" % ("present (deformable run)" if expect_volume else "absent (rigid run)"))
    for b in ("femur", "insert_contact", "insert"):
        check(b in declared, "block %s declared" % b)

    # The render view first, while few files are open: the readers hold many (the legacy reader
    # opens state.h5 once per data item it reads) and with the X connection opened after them,
    # (at a file descriptor above 1023, it seems) pvbatch aborted with "bad X server connection".
    view = CreateView("RenderView") if picture else None
    legacy = XDMFReader(FileNames=[xdmf2])
    t3 = Xdmf3ReaderT(FileName=[xdmf3])
    s3 = Xdmf3ReaderS(FileName=[xdmf3])
    readers = [("XDMF Reader (state-xdmf2.xmf)", legacy), ("Xdmf3ReaderT (state.xdmf)", t3),
               ("Xdmf3ReaderS (state.xdmf)", s3)]
    steps = None
    for label, r in readers:
        r.UpdatePipelineInformation()
        tv = list(r.TimestepValues)
        if steps is None:
            steps = tv
            matched = [min(range(len(times)), key=lambda i: abs(times[i] - t)) for t in tv]
            check(len(tv) >= 2 and all(abs(times[i] - t) <= 1e-12 * max(1.0, abs(t)) for i, t in zip(matched, tv)),
                  "%s: %d time steps, each a time_s of timeseries.csv" % (label, len(tv)))
            check(matched[0] == 0 and matched[-1] == len(rows) - 1,
                  "%s: the first (step 0) and last (step %d) rows are time steps" % (label, len(rows) - 1))
        else:
            check(tv == steps, "%s: the same %d time steps as the XDMF Reader" % (label, len(steps)))
    snap_rows = [min(range(len(times)), key=lambda i: abs(times[i] - t)) for t in steps]

    # the snapshot with the highest peak insert pressure, and the checked times
    def peak(i):
        return max(rows[i]["p_max_medial_MPa"], rows[i]["p_max_lateral_MPa"])
    k_peak = max(range(len(steps)), key=lambda k: peak(snap_rows[k]))
    probe = sorted({0, len(steps) // 2, len(steps) - 1, k_peak})

    # a block selection made once must match the same body at every time
    selections = {label: ExtractBlock(Input=r, Selectors=["/Root/insert_contact"]) for label, r in readers if r is not s3}
    cells = {}
    for k in probe:
        t = steps[k]
        for label, r in readers:
            r.UpdatePipeline(t)
            blocks = blocks_of(servermanager.Fetch(r))
            names = [n for n, _ in blocks]
            counts = [d.GetNumberOfCells() if d else -1 for _, d in blocks]
            if r is s3:
                check(len(blocks) == len(expected), "%s, t = %g s: %d pieces" % (label, t, len(blocks)))
            else:
                check(names == expected, "%s, t = %g s: blocks named %s" % (label, t, names))
            ref = cells.setdefault("counts", counts)
            check(counts == ref, "%s, t = %g s: cell counts %s" % (label, t, counts))
            if r is not s3 and "insert_contact" in expected:
                picked = selections[label]
                picked.UpdatePipeline(t)
                n = picked.GetDataInformation().GetNumberOfCells()
                want = ref[expected.index("insert_contact")] if len(ref) == len(expected) else -1
                check(n == want, "%s, t = %g s: ExtractBlock('/Root/insert_contact') gives %d cells (%d expected)"
                      % (label, t, n, want))
            if len(blocks) != len(expected):
                continue
            by_name = dict(zip(expected, [d for _, d in blocks]))
            if k == k_peak:
                want = peak(snap_rows[k])
                got = cell_array_max(by_name["insert_contact"], "pressure_MPa")
                if expect_volume:
                    check(got is not None and 0 < got <= want * (1 + 1e-6),
                          "%s, step %d: max insert_contact pressure_MPa %s <= timeseries.csv peak %.9g MPa "
                          "(deformable: nodal peak)" % (label, snap_rows[k], got, want))
                else:
                    check(got is not None and abs(got - want) <= 1e-6 * max(want, 1e-9),
                          "%s, step %d: max insert_contact pressure_MPa %s = timeseries.csv peak %.9g MPa"
                          % (label, snap_rows[k], got, want))
                values = cell_array(by_name["insert_contact"], "pressure_MPa") or []
                row = h5_row(os.path.join(run, "state.h5"), "/fields/insert_pressure", snap_rows[k], len(values))
                if row is None:
                    print("skipped: h5dump is not installed: the pressure row is not compared with state.h5")
                else:
                    bad = [i for i, (a, b) in enumerate(zip(values, row)) if abs(a - b) > 1e-6 * max(abs(b), 1e-6)]
                    check(len(row) == len(values) and not bad,
                          "%s, step %d: the %d pressure_MPa values = /fields/insert_pressure row %d (h5dump)%s"
                          % (label, snap_rows[k], len(values), snap_rows[k],
                             "" if not bad else "; first mismatch at %d: %g vs %g" % (bad[0], values[bad[0]], row[bad[0]])))
            if expect_volume and "insert_volume" in by_name:
                v = by_name["insert_volume"]
                hexes = v.GetNumberOfCells() > 0 and all(v.GetCellType(c) == 12 for c in range(v.GetNumberOfCells()))
                arrays = (v.GetCellData().GetArray("von_mises_MPa") is not None and
                          v.GetCellData().GetArray("eqps") is not None and
                          v.GetPointData().GetArray("displacement_mm") is not None)
                check(hexes and arrays, "%s, t = %g s: insert_volume has %d hexahedra with von_mises_MPa, eqps, "
                      "displacement_mm" % (label, t, v.GetNumberOfCells()))

    for e in selections.values():
        Delete(e)
    if not picture:
        print("skipped: --no-png: no picture of the insert")
        return finish(readers)
    # the picture: the insert (both of its blocks, selected by name in Xdmf3ReaderT) coloured by
    # pressure at the peak snapshot
    t = steps[k_peak]
    for _, r in (readers[0], readers[2]):
        Delete(r)
    insert = ExtractBlock(Input=t3, Selectors=["/Root/insert_contact", "/Root/insert"])
    view.ViewSize = [1000, 700]
    view.OrientationAxesVisibility = 0
    view.Background = [1, 1, 1]
    if hasattr(view, "UseColorPaletteForBackground"):
        view.UseColorPaletteForBackground = 0
    view.ViewTime = t
    shown = Show(insert, view)
    ColorBy(shown, ("CELLS", "pressure_MPa"))
    lut = GetColorTransferFunction("pressure_MPa")
    lut.ApplyPreset("Viridis (matplotlib)", True)
    lut.RescaleTransferFunction(0.0, peak(snap_rows[k_peak]))
    lut.NanColor = [0.75, 0.75, 0.75]  # the insert's triangles outside the contact zones
    shown.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.Title = "pressure (MPa), step %d" % snap_rows[k_peak]
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.1, 0.1, 0.1]
    view.ResetCamera()
    cam = view.GetActiveCamera()
    cam.SetPosition(0, 0, 1)
    cam.SetFocalPoint(0, 0, 0)
    cam.SetViewUp(0, 1, 0)
    view.ResetCamera()
    SaveScreenshot(png, view, ImageResolution=[1000, 700])
    check(os.path.isfile(png) and colour_fraction(png) > 0.05,
          "%s: the insert at step %d coloured by pressure (%.0f %% of the picture in colour)"
          % (png, snap_rows[k_peak], 100 * colour_fraction(png) if os.path.isfile(png) else 0))
    Delete(shown)
    Delete(insert)
    Delete(view)
    return finish(readers[1:2])


def finish(readers):
    for _, r in readers:
        Delete(r)
    if failures:
        print("paraview_open.py: %d check(s) failed" % len(failures))
        return 1
    print("paraview_open.py: all checks passed")
    return 0


def colour_fraction(png):
    """Share of the picture's pixels that are neither white nor grey."""
    from vtkmodules.vtkIOImage import vtkPNGReader
    r = vtkPNGReader()
    r.SetFileName(png)
    r.Update()
    img = r.GetOutput()
    a = img.GetPointData().GetScalars()
    n, nc = a.GetNumberOfTuples(), a.GetNumberOfComponents()
    coloured = 0
    for i in range(0, n, 7):
        px = [a.GetComponent(i, c) for c in range(min(nc, 3))]
        coloured += max(px) - min(px) > 40
    return coloured / math.ceil(n / 7)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
