"""Single-threaded CPU profile of a run on the bench theatre, by part (cProfile with a CPU timer).

    python scripts/profile_run.py [--size 4096]    # the theatre comes from scripts/bench.py

CPU seconds (``time.process_time``), so that other load on the machine does not count; each part
is the cumulative time of the functions that do it.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PARTS = [("reads (direct/warped)", "terrain.py:__getitem__"), ("slope (DEM + halo, Horn)", "terrain.py:block"),
         ("model (map_kernel)", "kernel.py:map_kernel"), ("COG conversion", "writers.py:to_cog"),
         ("quicklook", "quicklook.py:write_quicklook"), ("window writes", "writers.py:__setitem__"),
         ("read-back", "verify.py:verify_geotiff"), ("STAC Item", "stac.py:write_stac_item")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    a = ap.parse_args(argv)
    t0 = time.process_time()
    sys.path.insert(0, str(REPO / "scripts"))
    import bench
    import yaml

    from ngnrmm_map import pipeline
    from ngnrmm_map.config import load_run
    imports = time.process_time() - t0
    work = REPO / "out" / "bench" / f"theatre_{a.size}"
    bench.generate(work, a.size)
    cfg = bench.write_config(work, 512)
    c = yaml.safe_load(cfg.read_text())
    c["outputs"]["quicklook"] = True                       # as a user's run
    cfg.write_text(yaml.safe_dump(c))
    run = load_run(cfg)
    pr = cProfile.Profile(time.process_time)
    t = time.process_time()
    pr.enable()
    m = pipeline.run_pipeline(run, out_dir=work / "profile", overwrite=True, progress=False, scheduler="synchronous")
    pr.disable()
    total = time.process_time() - t
    st = pstats.Stats(pr)
    print(f"{'imports':28s} {imports:6.2f}\n{'whole run':28s} {total:6.2f}   timings {m['timings_s']}")
    for name, pat in PARTS:
        print(f"{name:28s} {sum(v[3] for k, v in st.stats.items() if pat in f'{k[0]}:{k[2]}'):6.2f}")


if __name__ == "__main__":
    main()
