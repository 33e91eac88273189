"""Reading results: Pareto fronts and hypervolume, and every figure."""
