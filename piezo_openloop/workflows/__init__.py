"""What the user commands do end to end: the papers' experiments (:mod:`.experiments`),
the default model (:mod:`.default_model`), the demo (:mod:`.demo`), the reproduction
report (:mod:`.results`) and the studies behind it (:mod:`.studies`)."""
