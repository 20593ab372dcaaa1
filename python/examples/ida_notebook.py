"""The paper's incremental dynamic analysis in a few lines, as in a notebook: run the study
(N = 1, 2, 4, 8; e_y = 0, 0.12, 0.24, 0.36 m; 0 and 90 degrees; scales 0.05 to 1.0) on the
built-in floor motion, then draw the performance curves (the limiting scaling of each
configuration, as in the paper's Fig. 15) when matplotlib is installed.

    python python/examples/ida_notebook.py [OUT_DIR]
"""

import sys

import numpy as np

import ris

out = sys.argv[1] if len(sys.argv) > 1 else None
study = ris.ida(out=out)
print(f"{study.summary['points_run']} runs in {study.summary['wall_s']:.1f} s "
      f"({study.summary['ms_per_point']:.1f} ms a run), {study.summary['failed']} failed")

perf = study.performance
print("columns of performance.csv:", ", ".join(perf))

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("matplotlib is not installed: no figure")
    sys.exit(0)

fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for ax, angle in zip(axes, (0.0, 90.0)):
    for n in np.unique(perf["cabinets"]):
        pick = (perf["cabinets"] == n) & (perf["angle_deg"] == angle)
        order = np.argsort(perf["ey_m"][pick])
        ax.plot(perf["ey_m"][pick][order], perf["limit_scale"][pick][order], "o-", label=f"N = {int(n)}")
    ax.set_title(f"loading angle {angle:.0f}°")
    ax.set_xlabel("eccentricity e_y (m)")
axes[0].set_ylabel("limiting scaling (largest scale without impact)")
axes[1].legend()
fig.tight_layout()
fig.savefig("ida_performance.png", dpi=120)
print("wrote ida_performance.png")
