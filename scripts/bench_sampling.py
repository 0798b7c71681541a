"""Cost of sampled forecasts: ``GPDM.sample_trajectories`` against a per-sample loop.

A 200-frame GPDM (a periodic SE(3) motion seen through a random linear map, D = 40; the
``se3`` latent with second-order dynamics, and the Euclidean baseline) draws 100 samples of
60 steps with their observations (target of issue 13: well under a second). The sides, timed
in interleaved rounds (``scripts/_timing.py``):

* **vectorised**: ``sample_trajectories(start, 60, 100, rng)``, all samples moving at once
  (one dynamics evaluation per step);
* **per-sample loop**: what one would write without it: for each sample, 60 steps of
  ``dynamics_predictive`` at its own state, a Gaussian draw and ``latent.step``, then the
  observation GP's mean;
* **mean prediction**: ``simulate(start, 60)`` once (one trajectory, the floor of 60
  sequential steps).

Ratios: loop / vectorised (the speed-up) and vectorised / mean prediction (what 100 samples
cost against one mean trajectory). Run ``python scripts/bench_sampling.py`` (writes
``data/results/bench_sampling.md``, about a minute); ``--quick`` for 3 rounds.
"""

from __future__ import annotations

import argparse

import _timing as T
import numpy as np

from mocap_gpdm.geometry import quaternion_from_rotation_vector
from mocap_gpdm.model.gpdm import GPDM

N_FRAMES, N_DIMS, N_SAMPLES, N_STEPS = 200, 40, 100, 60


def observations() -> np.ndarray:
    rng = np.random.default_rng(7)
    t = np.arange(N_FRAMES) * 0.2
    rotvec = np.stack([0.8 * np.sin(t), 0.5 * np.cos(t), 0.3 * np.sin(2 * t)], axis=1)
    translation = np.stack([np.cos(t), np.sin(t), 0.3 * np.sin(2 * t)], axis=1)
    features = np.concatenate([quaternion_from_rotation_vector(rotvec), translation], axis=1)
    return features @ rng.normal(size=(7, N_DIMS)) + 0.01 * rng.normal(size=(N_FRAMES, N_DIMS))


def per_sample_loop(model: GPDM, x: np.ndarray, before: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    out = []
    for _ in range(N_SAMPLES):
        X, prev = x[None], before[None]
        states = [X]
        for _ in range(N_STEPS):
            mean, var = model.dynamics_predictive(X, prev, noise=True)
            X, prev = model.latent.step(X, mean + np.sqrt(var)[:, None] * rng.standard_normal(mean.shape)), X
            states.append(X)
        out.append(model.reconstruct(np.concatenate(states)))
    return np.stack(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    T.add_timing_args(p, "sampling", rounds=7)
    args = T.finish_args(p.parse_args(argv))
    Y = observations()
    T.print_header(f"mocap_gpdm sampling: {N_SAMPLES} samples of {N_STEPS} steps of a {N_FRAMES}-frame model",
                   args.blas_threads)  # fmt: skip
    rows = []
    with T.MachineLoad() as load:
        for latent in ("se3", "euclidean"):
            model = GPDM(latent, order=2).fit(Y, max_iter=200)
            X = model.latent_points
            x, before = X[-1], X[-2]
            sides = {
                "vectorised": lambda m=model, x=x, b=before: m.sample_trajectories(
                    x, N_STEPS, N_SAMPLES, np.random.default_rng(0), previous=b
                ),
                "per-sample loop": lambda m=model, x=x, b=before: per_sample_loop(m, x, b, np.random.default_rng(0)),
                "mean prediction": lambda m=model, x=x, b=before: m.reconstruct(m.simulate(x, N_STEPS, previous=b)),
            }
            with T.blas_limits(T.resolve_threads(args.blas_threads, N_FRAMES)):
                blas = T.blas_description()
                tm = T.interleaved(sides, args.rounds, args.warmup)
            speedup = tm.ratio("per-sample loop", "vectorised")
            cost = tm.ratio("vectorised", "mean prediction")
            print(f"{latent} (order 2, BLAS: {blas})")
            for name in sides:
                print(f"  {tm.side_line(name)}")
            print(f"  per-sample loop / vectorised: {speedup.line()}\n  vectorised / mean prediction: {cost.line()}")
            rows.append((latent, tm, speedup, cost, blas))
    print(load.note())
    lines = T.markdown_header(
        f"Sampled forecasts: {N_SAMPLES} samples × {N_STEPS} steps of a {N_FRAMES}-frame GPDM (D = {N_DIMS})",
        T.command_line("bench_sampling.py", argv), rows[0][4], load, args.warmup,
        [(__doc__ or "").split("Ratios:")[0].split("\n\n", 1)[1].strip()],
    )  # fmt: skip
    lines += ["| latent | vectorised | per-sample loop | mean prediction | loop / vectorised | vectorised / mean |",
              "| --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for latent, tm, speedup, cost, _ in rows:
        cells = " | ".join(f"{T.fmt_seconds(tm.min(n))} (median {T.fmt_seconds(tm.median(n))})"
                           for n in ("vectorised", "per-sample loop", "mean prediction"))  # fmt: skip
        lines.append(
            f"| {latent} | {cells} | {speedup.min:.1f} (median {speedup.median:.1f}) | {cost.min:.1f} (median {cost.median:.1f}) |"
        )
    T.write_markdown(args.markdown, lines)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
