"""Optimisers behind one interface (base): the paper's HEGA (hega) and the runner that makes
independent runs and the plan of the best (runner). ``ALGORITHMS`` in base names them."""
