"""The steady model: how a forest changes the flow curve Q̃(h/d) at 29.5° (paper Fig. 6a).

Run: python examples/steady_forest.py [out.png]
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import pillarflow as pf  # noqa: E402

h_over_d = np.linspace(2, 25, 200)
fig, ax = plt.subplots(figsize=(5.5, 4))
for chi, colour in zip((0.0, 0.25, 0.51, 1.0), ("#0d0887", "#8405a7", "#d35171", "#fca636"),
                       strict=True):
    inertial = pf.predict(29.5, h_over_d, chi)
    noninertial = pf.predict(29.5, h_over_d, chi, cd=0.0)
    ax.plot(h_over_d, inertial.Q_tilde, color=colour, label=f"χ = {chi:g} cm⁻²")
    ax.plot(h_over_d, noninertial.Q_tilde, "--", color=colour)
    arrested = h_over_d[inertial.state == "arrested"]
    if arrested.size:
        print(f"chi = {chi:4.2f} cm^-2: the averaged model arrests layers of h/d >= "
              f"{arrested[0]:.1f}")
ax.set(xlabel="h/d", ylabel="Q̃", ylim=(0, 120), title="θ = 29.5° (solid: C_d = 3, dashed: 0)")
ax.legend()
out = sys.argv[1] if len(sys.argv) > 1 else "steady_forest.png"
fig.savefig(out, dpi=100)
print(f"wrote {out}")
