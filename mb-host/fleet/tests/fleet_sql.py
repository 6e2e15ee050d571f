"""Runs schemas/fleet.sql unchanged on Apache DataFusion or Apache Spark (local mode) over
fleet datasets written by `mb-host export --parquet`, and prints the result rows as JSON.

    python fleet_sql.py datafusion|spark SQL_FILE DATASET...

Prints {"results": [{"dataset": d, "rows": [...], "seconds": s}, ...], "peak_rss_bytes": n}:
one engine session serves every dataset (a Spark JVM starts once), `seconds` is the query
alone (registration, execution and collection), peak RSS is the whole process's.
"""

import json
import os
import resource
import shutil
import sys
import time


def datafusion_runner():
    import datafusion
    import pyarrow

    ctx = datafusion.SessionContext()

    def run(rides_dir, sql):
        ctx.register_parquet("rides", rides_dir + os.sep)
        table = pyarrow.Table.from_batches(ctx.sql(sql).collect())
        ctx.deregister_table("rides")
        return table.to_pylist()

    return run


def spark_runner():
    from pyspark.sql import SparkSession

    spark = (
        SparkSession.builder.master("local[2]")
        .appName("fleet-sql")
        .config("spark.ui.enabled", "false")
        .config("spark.ui.showConsoleProgress", "false")
        .config("spark.sql.shuffle.partitions", "4")
        .config("spark.driver.memory", "1g")
        .getOrCreate()
    )
    spark.sparkContext.setLogLevel("ERROR")

    def run(rides_dir, sql):
        spark.read.parquet(rides_dir).createOrReplaceTempView("rides")
        return [r.asDict() for r in spark.sql(sql).collect()]

    return run


def main():
    engine, sql_file = sys.argv[1], sys.argv[2]
    datasets = sys.argv[3:]
    with open(sql_file, encoding="utf-8") as f:
        sql = f.read()
    # Exit status 3: the engine is not installed (the Rust tests skip outside CI, fail in CI).
    if engine == "spark" and not (os.environ.get("JAVA_HOME") or shutil.which("java")):
        print("no Java runtime (java on PATH or JAVA_HOME) for Spark", file=sys.stderr)
        sys.exit(3)
    try:
        run = {"datafusion": datafusion_runner, "spark": spark_runner}[engine]()
    except ImportError as e:
        print(f"{engine}: {e}", file=sys.stderr)
        sys.exit(3)
    results = []
    for dataset in datasets:
        start = time.perf_counter()
        # The file's query as it is; each dataset's rides folder is the table `rides` in turn.
        rows = run(os.path.join(dataset, "rides"), sql)
        results.append({"dataset": dataset, "rows": rows, "seconds": time.perf_counter() - start})
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    json.dump({"results": results, "peak_rss_bytes": peak}, sys.stdout)


if __name__ == "__main__":
    main()
