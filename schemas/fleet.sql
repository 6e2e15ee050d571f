-- Fleet aggregation over the `rides` table of a fleet dataset (schemas/fleet-dataset.md,
-- written by `mb-host export --parquet`). Standard SQL that DataFusion, Ballista and Spark run
-- unchanged; it gives the numbers of `mb-host fleet --json`, row for row.
--
-- Register the dataset's rides folder as a table named `rides` first (see the dataset doc).
-- The query reads only columns inside the files, never the partition folders' names, whose
-- types each engine infers differently.
--
-- One row per box, month and driving mode: distance, fuel, l/100 km (total fuel over total
-- distance of the rides that have both), CO2, the per-ride l/100 km mean and spread, and the
-- box-month's VC saving: Welch's t-test of the original rides' l/100 km against the VC
-- rides', the saving and its 95 % interval relative to the original mean. Student's t 97.5 %
-- quantile is the Cornish-Fisher expansion (Abramowitz & Stegun 26.7.5) in 1/df, the same
-- closed form as mb-fleet's welch::t_975.
WITH per_mode AS (
    SELECT
        box_id,
        ride_month,
        driving_mode,
        COUNT(*) AS rides,
        SUM(distance_km) AS distance_km,
        SUM(fuel_ml) / 1e3 AS fuel_l,
        SUM(CASE WHEN distance_km IS NOT NULL THEN fuel_ml END)
            / (1e1 * NULLIF(SUM(CASE WHEN fuel_ml IS NOT NULL THEN distance_km END), 0e0))
            AS l_per_100km,
        SUM(co2_g) / 1e3 AS co2_kg,
        COUNT(l_per_100km) AS ride_l_per_100km_n,
        AVG(l_per_100km) AS ride_l_per_100km_mean,
        VAR_SAMP(l_per_100km) AS ride_l_per_100km_var
    FROM rides
    GROUP BY box_id, ride_month, driving_mode
),
pairs AS (
    SELECT
        o.box_id,
        o.ride_month,
        o.ride_l_per_100km_mean AS mean_o,
        v.ride_l_per_100km_mean AS mean_v,
        o.ride_l_per_100km_var / o.ride_l_per_100km_n AS a,
        v.ride_l_per_100km_var / v.ride_l_per_100km_n AS b,
        o.ride_l_per_100km_n AS n_o,
        v.ride_l_per_100km_n AS n_v
    FROM per_mode o
    JOIN per_mode v ON o.box_id = v.box_id AND o.ride_month = v.ride_month
    WHERE o.driving_mode = 'original' AND v.driving_mode = 'vc'
        AND o.ride_l_per_100km_n >= 2 AND v.ride_l_per_100km_n >= 2
),
welch AS (
    SELECT
        box_id,
        ride_month,
        mean_o,
        mean_v,
        SQRT(a + b) AS se,
        (a + b) * (a + b) / (a * a / (n_o - 1) + b * b / (n_v - 1)) AS df
    FROM pairs
    WHERE a + b > 0e0 AND mean_o <> 0e0
),
quantile AS (
    SELECT
        w.*,
        c.z
            + (POWER(c.z, 3) + c.z) / 4e0 / w.df
            + (5e0 * POWER(c.z, 5) + 16e0 * POWER(c.z, 3) + 3e0 * c.z) / 96e0 / POWER(w.df, 2)
            + (3e0 * POWER(c.z, 7) + 19e0 * POWER(c.z, 5) + 17e0 * POWER(c.z, 3) - 15e0 * c.z)
                / 384e0 / POWER(w.df, 3)
            + (79e0 * POWER(c.z, 9) + 776e0 * POWER(c.z, 7) + 1482e0 * POWER(c.z, 5)
                - 1920e0 * POWER(c.z, 3) - 945e0 * c.z) / 92160e0 / POWER(w.df, 4)
            AS t975
    FROM welch w
    -- The standard normal 97.5 % quantile.
    CROSS JOIN (SELECT 1.959963984540054e0 AS z) c
),
saving AS (
    SELECT
        box_id,
        ride_month,
        1e2 * (mean_o - mean_v) / mean_o AS vc_saving_percent,
        1e2 * (mean_o - mean_v - t975 * se) / mean_o AS vc_saving_ci_low_percent,
        1e2 * (mean_o - mean_v + t975 * se) / mean_o AS vc_saving_ci_high_percent,
        (mean_o - mean_v) / se AS welch_t,
        df AS welch_df
    FROM quantile
)
SELECT
    p.box_id,
    p.ride_month,
    p.driving_mode,
    p.rides,
    p.distance_km,
    p.fuel_l,
    p.l_per_100km,
    p.co2_kg,
    p.ride_l_per_100km_n,
    p.ride_l_per_100km_mean,
    SQRT(p.ride_l_per_100km_var) AS ride_l_per_100km_sd,
    s.vc_saving_percent,
    s.vc_saving_ci_low_percent,
    s.vc_saving_ci_high_percent,
    s.welch_t,
    s.welch_df
FROM per_mode p
LEFT JOIN saving s ON p.box_id = s.box_id AND p.ride_month = s.ride_month
ORDER BY p.box_id, p.ride_month, p.driving_mode
