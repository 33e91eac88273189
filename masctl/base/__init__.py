"""The base layer: errors, configuration reading, JSON, atomic writes, the registry idiom,
CPU settings, the compile cache and the progress bar. It imports nothing else of masctl."""
