"""PIV loader throughput: frames per second read by each format's loader, on one core.

Reads the shared measured files (``../shared/data/piv`` beside the checkout, or ``--data``)
repeatedly through :func:`oslkit_plugins.piv.read_series` — detection, parsing, masking,
calibration and stacking included — and reports frames per second per format. Formats without
a shared file are made first, in a temporary folder, from the shared ones: the DaVis text export
and OpenPIV ``.vec`` from the jet and the OpenPIV text, the ``.npz`` and netCDF layouts by
converting the jet (``piv convert``'s writers).

Usage::

    python benchmarks/piv_loaders.py              # at least 1 s of reads per format
    python benchmarks/piv_loaders.py --seconds 3
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import logging  # noqa: E402
import platform  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from oslkit_plugins.piv import read_frames, read_series, write_netcdf, write_npz  # noqa: E402

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "piv"


def _davis_txt(jet_file: Path, out: Path) -> Path:
    f = read_frames(jet_file)
    gx, gy = np.meshgrid(f.x * 1e3, f.y * 1e3)
    ny, nx = f.u.shape[1:]
    with open(out, "w") as fh:
        fh.write(f'#DaVis 8.4.0 2D-vector 16 {ny} {nx} "position" "mm" "position" "mm" '
                 f'"velocity" "m/s"\nx y Vx Vy isValid\n')
        np.savetxt(fh, np.stack([gx.ravel(), gy.ravel(), f.u[0].ravel(), f.v[0].ravel(),
                                 f.valid[0].ravel().astype(float)], 1), fmt="%.7g", delimiter="\t")
    return out


def inputs(data: Path, tmp: Path) -> dict[str, Path]:
    jet = data / "pivmat_jet"
    series = read_series(jet)
    write_npz(tmp / "jet.npz", series.frames, series.scalars)
    write_netcdf(tmp / "jet.nc", series.frames, series.scalars)
    vec = tmp / "exp1_001_b.vec"
    shutil.copyfile(data / "openpiv" / "exp1_001_b.txt", vec)
    return {
        "insight (.vec, 5 × 63×63)": data / "insight",
        "davis_vc7 (.vc7, 3 × 128×128)": jet,
        "davis_txt (export, 1 × 128×128)": _davis_txt(jet / "B00001.VC7", tmp / "B00001.txt"),
        "openpiv (.txt, 1 × 22×30)": data / "openpiv" / "exp1_001_b.txt",
        "openpiv (.vec, 1 × 22×30)": vec,
        "pivlab (.mat v7.3, 2 × 8×10)": data / "pivlab" / "test_pivlab.mat",
        "npz layout (3 × 128×128)": tmp / "jet.npz",
        "netcdf layout (3 × 128×128)": tmp / "jet.nc",
    }


def measure(path: Path, seconds: float) -> tuple[float, int, int]:
    """(frames per second, frames per read, reads) over at least ``seconds``."""
    read_series(path)  # warm-up: imports, file cache
    reads, frames, start = 0, 0, time.perf_counter()
    while True:
        frames += read_series(path).frames.n_frames
        reads += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds and reads >= 3:
            return frames / elapsed, frames // reads, reads


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared piv folder")
    parser.add_argument("--seconds", type=float, default=1.0, help="minimum time per format")
    args = parser.parse_args(argv)
    if not args.data.exists():
        sys.stderr.write(f"shared PIV data not found at {args.data} (use --data)\n")
        return 2
    logging.disable(logging.INFO)  # the loaders log each read at INFO
    print(f"PIV loader throughput — Python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, one thread; ≥ {args.seconds:g} s of repeated reads each\n")
    print(f"| {'format':<34} | frames/read | reads | frames/s |")
    print(f"|{'-' * 36}|-------------|-------|----------|")
    with tempfile.TemporaryDirectory() as tmp:
        for name, path in inputs(args.data, Path(tmp)).items():
            fps, per, reads = measure(path, args.seconds)
            print(f"| {name:<34} | {per:>11} | {reads:>5} | {fps:>8.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
