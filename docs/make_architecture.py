"""Draws docs/architecture.svg, the data path of one cycle (python docs/make_architecture.py)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

BOXES = {  # name: (x, y, w, h, title, subtitle)
    "law": (0.2, 3.0, 2.0, 1.0, "time-law", "planners.time_laws"),
    "path": (3.0, 3.9, 2.4, 0.8, "path sample", "planners.tss.*_path"),
    "cons": (3.0, 2.9, 2.4, 0.8, "constraints", "planners.tss.constraints.*"),
    "scal": (3.0, 1.9, 2.4, 0.8, "bound scaling", "planners.tss.scaling (Alg. 1, 2)"),
    "filt": (3.0, 0.9, 2.4, 0.8, "jerk / accel filter", "planners.filters (ch. 1)"),
    "guard": (6.4, 2.4, 2.0, 1.0, "LimitGuard", "rtcore.limit_guard"),
    "drv": (9.2, 2.4, 2.0, 1.0, "driver", "drivers.zenoh / drivers.can"),
    "plant": (9.2, 0.6, 2.0, 1.0, "plant / robot", "sim_backends (MuJoCo, CiA 402)"),
}
ARROWS = [  # from, to, label, label position
    ("law", "path", "s_d, ṡ_d, s̈_d", (1.2, 4.25)),
    ("path", "cons", "q', q'', q''' (ṡ, s̈ predicted)", (4.3, 3.75)),
    ("cons", "scal", "[R±, S±, U±]", (4.3, 2.75)),
    ("scal", "filt", "filter bounds", (4.3, 1.75)),
    ("filt", "guard", "q, q̇, q̈", (5.95, 1.75)),
    ("guard", "drv", "checked", (8.5, 3.05)),
    ("drv", "plant", "joint_ref / CSP", (10.3, 1.95)),
    ("plant", "cons", "measured state (motor voltage)", (6.0, 0.05)),
]


def _anchor(box, side):
    x, y, w, h = BOXES[box][:4]
    return {"r": (x + w, y + h / 2), "l": (x, y + h / 2), "t": (x + w / 2, y + h),
            "b": (x + w / 2, y)}[side]


def main() -> None:
    fig, ax = plt.subplots(figsize=(11.5, 5.2))
    ax.set_xlim(0, 11.5)
    ax.set_ylim(0, 5.2)
    ax.axis("off")
    ax.add_patch(FancyBboxPatch((2.8, 0.7), 2.8, 4.2, boxstyle="round,pad=0.05", fc="#f3f6fb",
                                ec="#7f93b5", lw=1.0))
    ax.text(4.2, 4.95, "scaling engine  (planners.tss.engine, one numba kernel per cycle)",
            ha="center", va="bottom", fontsize=9, color="#334")
    for name, (x, y, w, h, title, sub) in BOXES.items():
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.03", fc="white", ec="#345"))
        ax.text(x + w / 2, y + h * 0.62, title, ha="center", va="center", fontsize=10, weight="bold")
        ax.text(x + w / 2, y + h * 0.27, sub, ha="center", va="center", fontsize=7.5, color="#456")
    sides = {("law", "path"): ("r", "l"), ("path", "cons"): ("b", "t"), ("cons", "scal"): ("b", "t"),
             ("scal", "filt"): ("b", "t"), ("filt", "guard"): ("r", "l"), ("guard", "drv"): ("r", "l"),
             ("drv", "plant"): ("b", "t"), ("plant", "cons"): ("b", "b")}
    for a, b, label, (lx, ly) in ARROWS:
        sa, sb = sides[(a, b)]
        p, q = _anchor(a, sa), _anchor(b, sb)
        style = "arc3,rad=-0.35" if (a, b) == ("plant", "cons") else "arc3,rad=0.0"
        ax.add_patch(FancyArrowPatch(p, q, arrowstyle="-|>", mutation_scale=12, lw=1.1,
                                     color="#234", connectionstyle=style))
        ax.text(lx, ly, label, fontsize=7.5, color="#a33")
    ax.text(6.4, 4.3, "pipeline (rtcore.pipeline): blocks on one signal bank;\n"
            "a block = engine + its records (planners.tss.*_block, planners.sas)",
            fontsize=8, color="#334")
    out = Path(__file__).resolve().parent / "architecture.svg"
    fig.savefig(out, bbox_inches="tight", metadata={"Date": None})
    print(out)


if __name__ == "__main__":
    main()
