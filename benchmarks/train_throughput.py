"""PPO training throughput of the paper and fast presets (and IPPO in the market), side by
side in one run, with the machine's fp32 matmul roofline.

    python benchmarks/train_throughput.py [--quick] [--json FILE]

The measurement is :func:`normrl.bench.train.train_section` (``normrl bench --only train``):
per preset, compile time (the first chunk of updates) and env-steps/s after compilation, one
trial; the paper preset's fraction of the roofline from the network FLOPs per env step (one
actor+critic forward in the rollout, and per epoch a forward and a backward pass, counted as
3 forwards).
"""

from __future__ import annotations

import _common


def main() -> None:
    args = _common.parser(__doc__.splitlines()[0]).parse_args()
    from normrl.bench.train import train_section

    info = _common.machine()
    _common.print_machine(info)
    _common.write_json(args.json, {"machine": info, **train_section(args.quick)})


if __name__ == "__main__":
    main()
