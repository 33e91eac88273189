"""The engine: noise, the scanned step loop, and the batched, padded, sharded calls of it."""
