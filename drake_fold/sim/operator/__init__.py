"""The simulated person: their fold script, body and hand, and the Drake system that plays them."""
