"""Write the viewer layouts of ``mocap_gpdm.viz.blueprint`` as ``.rbl`` files into ``viewers/``.

The model layouts (``model_<latent>.rbl``) are those of
:func:`mocap_gpdm.presentation.model_layout` of each built-in latent space, the sampled
forecast's (``forecast_<latent>.rbl``, of ``predict --samples --rrd``) those of
:func:`mocap_gpdm.presentation.forecast.forecast_layout`: no recording's camera numbers,
the skeleton views following their body centres, the latent view's camera the viewer's.

Recordings embed their layout already; the files are for recordings made by other tools
under the application id ``mocap_gpdm``, or to restore the layout after rearranging the
panels: ``rerun recording.rrd viewers/model_se3.rbl``, ``rerun forecast.rrd viewers/forecast_se3.rbl``.

Run ``python scripts/make_blueprints.py``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mocap_gpdm.presentation import model_layout
from mocap_gpdm.presentation.forecast import forecast_layout
from mocap_gpdm.viz.blueprint import clip_blueprint, forecast_blueprint, model_blueprint

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=ROOT / "viewers")
    p.add_argument("--application-id", default="mocap_gpdm")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    layouts = {"clip.rbl": clip_blueprint()}
    for latent in ("se3", "so3", "euclidean"):
        layouts[f"model_{latent}.rbl"] = model_blueprint(model_layout(latent))
        layouts[f"forecast_{latent}.rbl"] = forecast_blueprint(forecast_layout(latent))
    for name, blueprint in layouts.items():
        blueprint.save(args.application_id, args.out / name)
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
