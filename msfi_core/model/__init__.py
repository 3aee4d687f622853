"""The MSFI problem: scenarios and their settings (scenario, settings), the constraint table
(constraints), the candidate table and decoding of a chromosome (problem), one leg's compiled
evaluation with its penalties (legs) and the closed-form IC repair sets (repair)."""
