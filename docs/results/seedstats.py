"""`pm`: a seed mean with its sample standard deviation, formatted as compare's report.md does
(`trainer-host/src/compare/report.rs`, `pm`), for the scripts beside the reports."""
import math


def pm(values, digits):
    """`mean +- sd` of the values that are not None (`mean` alone for one, `-` for none)."""
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    m = sum(values) / len(values)
    if len(values) < 2:
        return f"{m:.{digits}f}"
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))
    return f"{m:.{digits}f} +- {sd:.{digits}f}"
