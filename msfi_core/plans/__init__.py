"""Plans: the plan file (plan), the independent re-propagation check (verify), trajectory samples
(trajectory) and the PNG report (report)."""
