import csv
import os

import numpy as np

import objao
from objao.bench import run_benchmark, write_rows
from conftest import DATA


def test_bench_rows_and_csv(tmp_path):
    knight = os.path.join(DATA, "knight.off")
    ref = tmp_path / "ref.npy"
    np.save(ref, objao.ambient_occlusion(objao.load_mesh(knight), rays=1024, seed=99))
    rows = run_benchmark([knight], ["raytrace:16", "raytrace:256", "embree-plain:16", "exact"],
                         repeats=1, reference=str(ref), out=None)
    by = {r["method"]: r for r in rows}
    assert by["raytrace:256"]["mae"] < by["raytrace:16"]["mae"]
    assert by["embree-plain:16"]["mae"] > by["raytrace:16"]["mae"]  # random vs stratified
    assert all(r["seconds"] > 0 and r["compile_s"] >= 0 for r in rows)
    write_rows(rows, tmp_path / "b.csv", tmp_path / "b.json")
    with open(tmp_path / "b.csv") as fh:
        back = list(csv.DictReader(fh))
    assert [r["method"] for r in back] == [r["method"] for r in rows]
    assert float(back[0]["mae"]) == rows[0]["mae"]
