"""Parts every estimator family shares: data-derived defaults and validation, one 2D grid and histogram,
one sub-pixel peak, interpolation between segment centres, linking across frames, Kalman/RTS smoothers,
the choice between a random-walk and a smooth motion model, and relaying inner warnings."""
