#!/usr/bin/env python3
"""Cost against faces from criterion's results of `cargo bench -p foldmold-core --bench pipeline`.

    python3 bench/scaling.py [target/criterion]

Prints a Markdown table per mesh family: faces, median time, time per face, and the exponent b of time ~ faces^b
fitted between each size and the next (log of the time ratio over log of the face ratio), with what n log n would
give over the same step for comparison (b of n log n is 1 + log(log n2 / log n1) / log(n2 / n1)).
"""

import json
import math
import pathlib
import sys

# Nominal size -> actual faces of the bench meshes (core/benches/pipeline.rs).
FACES = {
    "torus": {100: 98, 1000: 968, 10000: 10082, 100000: 100352, 200000: 199712},
    "scan": {100: 100, 1000: 1000, 10000: 10000, 100000: 100000, 200000: 200000},
}


def main() -> None:
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion") / "pipeline"
    for family, sizes in FACES.items():
        rows = []
        for nominal, faces in sorted(sizes.items()):
            est = root / family / str(nominal) / "new" / "estimates.json"
            if not est.exists():
                continue
            median_ns = json.loads(est.read_text())["median"]["point_estimate"]
            rows.append((faces, median_ns / 1e6))
        if not rows:
            continue
        print(f"\n{family}\n")
        print("| faces | median ms | µs per face | exponent to next size | n log n would be |")
        print("| ---: | ---: | ---: | ---: | ---: |")
        for i, (n, ms) in enumerate(rows):
            if i + 1 < len(rows):
                n2, ms2 = rows[i + 1]
                b = math.log(ms2 / ms) / math.log(n2 / n)
                nlogn = 1 + math.log(math.log(n2) / math.log(n)) / math.log(n2 / n)
                step = f"{b:.2f} | {nlogn:.2f}"
            else:
                step = "– | –"
            print(f"| {n} | {ms:.1f} | {1000 * ms / n:.1f} | {step} |")
        if len(rows) > 1:
            (n1, t1), (n2, t2) = rows[0], rows[-1]
            print(f"\nover {n1}–{n2} faces: exponent {math.log(t2 / t1) / math.log(n2 / n1):.2f}")


if __name__ == "__main__":
    main()
