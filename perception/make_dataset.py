"""Render a simulated grasp dataset: ``python -m perception.make_dataset --out DIR --scenes N --seed S``.

A thin shim: the generator lives in `cell.dataset.generate` because it needs the simulator (the cell).
`perception` itself stays free of `cell` imports; only this command-line entry point reaches into it.
"""

from __future__ import annotations


def main(argv: list[str] | None = None) -> int:
    from cell.dataset.generate import main as generate_main

    return generate_main(argv, prog="python -m perception.make_dataset")


if __name__ == "__main__":
    raise SystemExit(main())
