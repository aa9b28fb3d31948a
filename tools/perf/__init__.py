"""The performance suite (`rowpilot perf`): every figure as a ratio against its anchor."""
