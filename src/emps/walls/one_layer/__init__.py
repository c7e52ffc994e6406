"""The report's one-layer wall (eq 19-29): the model (``model``), its terms in the step (``terms``),
the exact sums of the removed layers (``tables``), its wall elements (``geometry``) and the fit of
the report's polynomials (``wallfit``)."""
