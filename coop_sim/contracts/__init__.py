"""What crosses a boundary of coop-sim: error types, the direction vocabulary, result columns and
the wire contract (schemas, key expressions, feedback reasons). Imports nothing of coop-sim."""
