"""The light-rail service of scenario.toml on ballasted and on slab track, with floating and
with earthed substations: four runs, the rail potential envelope along the climb (track
t2) of each in one figure, their stray current over time in another, and a table of the
rail potential and stray current figures.

    .venv/bin/python examples/stray-current/variants.py --out results/stray-current
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import railwatt  # noqa: E402

HERE = Path(__file__).parent
#: The stray current figure's moving mean (s): a tram's start lasts about this long.
MEAN_S = 60
#: (label, rails' conductance to earth (S/km), substations earthed through 0.5 ohm)
VARIANTS = [
    ("ballast, floating", 0.5, False),
    ("ballast, earthed", 0.5, True),
    ("slab, floating", 0.05, False),
    ("slab, earthed", 0.05, True),
]


def variant_text(base: str, g_s_per_km: float, earthed: bool) -> str:
    """The scenario text with its conductance to earth and, if `earthed`, every
    substation earthed through 0.5 ohm."""
    text = re.sub(r"rail_earth_s_per_km = [0-9.]+", f"rail_earth_s_per_km = {g_s_per_km}", base, count=1)
    if earthed:
        text = text.replace(
            "internal_ohm = 0.033\n", 'internal_ohm = 0.033\nearthing = "earthed"\nearthing_ohm = 0.5\n'
        )
    return text.replace(
        'infrastructure = "../paper-lightrail/', f'infrastructure = "{(HERE.parent / "paper-lightrail").as_posix()}/'
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/stray-current", help="results folder (one subfolder per variant)")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = (HERE / "scenario.toml").read_text(encoding="utf-8")
    fig, ax = plt.subplots(figsize=(8, 4))
    fig_stray, ax_stray = plt.subplots(figsize=(8, 3.5))
    rows = []
    for label, g, earthed in VARIANTS:
        name = label.replace(", ", "-")
        path = out / f"{name}.toml"
        path.write_text(variant_text(base, g, earthed), encoding="utf-8")
        res = railwatt.Scenario.load(path).run(progress=False)
        res.write(out / name)
        rail = res.rail_potential
        assert rail is not None
        t2 = rail[rail["track"] == "t2"].sort_values("s_m")
        line = ax.plot(t2["s_m"], t2["max_v"], label=label)[0]
        ax.plot(t2["s_m"], t2["min_v"], color=line.get_color())
        stray = res.stray_current
        assert stray is not None
        total = stray.groupby("time_s")["stray_current_a"].sum()
        ax_stray.plot(total.index, total.rolling(MEAN_S, min_periods=1).mean(), label=label)
        rp, sc = res.summary["rail_potential"], res.summary["stray_current"]
        rows.append(
            f"| {label} | {g} | {rp['min_v']:.1f} | {rp['max_v']:.1f} | {sc['mean_a']:.2f} | "
            f"{sc['mean_ma_per_m']:.3f} | {sc['ah_per_km_per_day']:.2f} | {res.summary['energy_kwh']['earth_losses']:.3f} |"
        )
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set_xlabel("position on track t2 (m)")
    ax.set_ylabel("rail potential against earth (V)")
    ax.set_title("Rail potential envelope (highest and lowest over the run)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "rail_potential_t2.png", dpi=100)
    ax_stray.set_xlabel("time (s)")
    ax_stray.set_ylabel("stray current (A)")
    ax_stray.set_title(f"Stray current leaving the rails, all tracks ({MEAN_S} s moving mean)")
    ax_stray.legend()
    fig_stray.tight_layout()
    fig_stray.savefig(out / "stray_current.png", dpi=100)
    print("| variant | S/km | lowest V | highest V | stray A (mean) | mA/m | A h/km/day | earth losses kWh |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
