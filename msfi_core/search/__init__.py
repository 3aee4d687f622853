"""Optimisers behind one interface (base): the paper's HEGA (hega), the decomposition (beam), the
memetic GA (memetic), their parts (flybys, polish), and independent runs of any of them (runs).
``ALGORITHMS`` in base names them; the plan pipeline above them is msfi_core/pipeline.py."""
