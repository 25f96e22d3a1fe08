"""gem3d evaluation: protocols, metrics, baselines, results, leaderboard, benchmarks."""
