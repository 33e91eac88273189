"""Reading results: Pareto fronts and hypervolume, masctl pareto's report, and the figures."""
