"""`quickster-hil sweep SPEC.toml --out DIR`: many full-stack runs on Ray (DESIGN §8.1).

A spec (spec.py) names a scenario, fixed `run` arguments, grid axes and at most one bisection
axis. Every point is one real `quickster-hil run` in a subprocess (worker.py) on a private bus
of its own, in DIR/points/<slug>-<key>/. The engine (engine.py) runs points on Ray (local by
default, a cluster by --address), skips points finished by an earlier sweep into the same DIR
(store.py, keyed by the point's run arguments), retries failed ones and drives the bisections
(points.py). report.py writes DIR/results.csv, DIR/bisect.csv and DIR/report.md with figures.
"""
