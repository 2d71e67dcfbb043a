"""The paper's scenarios (drop, flight test, hops, trade study) and the calibration search behind them."""
