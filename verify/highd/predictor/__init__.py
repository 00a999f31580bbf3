"""A learned cut-in and TTC predictor on highD-format recordings, beside two rule baselines
(docs/predictor.md): samples and features (:mod:`.features`), targets from extracted cut-in
events (:mod:`.labels`), the baselines (:mod:`.baselines`), the LightGBM models and their
JSON file (:mod:`.model`), the metrics (:mod:`.metrics`) and the evaluation table
(:mod:`.evaluate`)."""
