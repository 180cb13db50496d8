# The "plain polars script" of issue 29, for the side-by-side timing of `meta ingest`
# (docs/benchmarks.md): it parses the SA export and the axis log, pairs each tip P with
# its retracted tip P' and its axis-log row, and writes parquet. It does less than meta
# (no base frame, no checks, no rejects, no duplicates, no hashes).
#   meta simulate --out s1m --identify 416000 --verify 84000
#   mkdir -p out && /usr/bin/time -v python3 tests/reference/ingest_script.py s1m out
# (Python polars: pip install polars)
import sys
import polars as pl

src, out = sys.argv[1], sys.argv[2]
pts = pl.read_csv(f"{src}/points.txt", skip_rows=5, has_header=False,
                  new_columns=["collection", "group", "point", "x", "y", "z"],
                  schema_overrides={"point": pl.Utf8, "group": pl.Utf8})
pts = pts.with_columns(pl.col("group").str.strip_chars(), pl.col("point").str.strip_chars())
axes = pl.read_csv(f"{src}/axes.csv", schema_overrides={"pose": pl.Utf8})
tip = pts.filter(pl.col("group") == "P").select("point", "x", "y", "z")
ret = pts.filter(pl.col("group") == "P'").select(
    "point", pl.col("x").alias("xr"), pl.col("y").alias("yr"), pl.col("z").alias("zr"))
poses = tip.join(ret, on="point").join(axes, left_on="point", right_on="pose")
poses.write_parquet(f"{out}/poses.parquet")
pts.write_parquet(f"{out}/points.parquet")
print(poses.shape, pts.shape)
