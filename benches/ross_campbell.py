# Usage: python benches/ross_campbell.py tests/ross/compressor_example.toml 17 3
# (in a Python environment with ross-rotordynamics 2.3; OMP_NUM_THREADS=1
# OPENBLAS_NUM_THREADS=1 for one BLAS thread, as in benches/README.md).
# ROSS 2.3 Campbell diagram of its compressor example: 61 speeds inside the
# bearing and seal tables (418.88..1151.92 rad/s), as the samd-opt bench.
# ROSS keeps results per rotor object, so every timed run loads a fresh
# rotor; a first run on other speeds compiles and warms up.
import sys, time, warnings
import numpy as np
warnings.filterwarnings("ignore")
import ross as rs
path, nfreq, repeats = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
speeds = np.linspace(418.87902047863906, 1151.9173063162575, 61)
rs.Rotor.load(path).run_campbell(np.array([400.0, 410.0]), frequencies=nfreq)
times = []
for _ in range(repeats):
    rotor = rs.Rotor.load(path)
    t = time.perf_counter()
    c = rotor.run_campbell(speeds, frequencies=nfreq)
    times.append(time.perf_counter() - t)
print("ross", rs.__version__, "dofs", rotor.ndof, "frequencies", nfreq, "times_s", " ".join(f"{x:.3f}" for x in times), "median", f"{np.median(times):.3f}")
