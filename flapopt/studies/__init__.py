"""Reproductions of the seed's studies, kept apart from the library core.

One module per chapter or study; nothing in :mod:`flapopt` below this package imports it.

ch2_modal
    Ch. 2 §2.3–2.4: forward-flight and hover examples, excitation terms (time and PSD),
    responses to each forcing term, beat, sensitivity studies, strains (Fig. 2.5–2.15).
ch2_analytic
    The time-invariant approximation (Eq. 2.17–2.21) and Appendix B's approximate analytic
    solutions (all fourteen terms), compared with numerical integration (Fig. 2.9).
ch3_stage
    Ch. 3 predictions for the two-axis stage (Table 3.2 wing, Fig. 3.9–3.16).
ch3_measurement
    Strain-gauge processing: Eq. 3.1, FFT magnitudes, the §3.1.2 baseline, CSV logs.
ch5_example_one
    Ch. 5 §5.2.2 Example One (Eq. 5.7–5.15, Fig. 5.2–5.3).
figures
    The PNG figures of the studies.
reproduce
    The registry of studies behind ``flapopt reproduce`` and the REPRODUCTION.md writer.
verdicts
    The rows of the report and their verdicts: tolerances, computed claims, the expected table.
"""
