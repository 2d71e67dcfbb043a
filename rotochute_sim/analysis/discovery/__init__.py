"""Discovery: what the model lacks, split along its own axes (as PySINDy splits its pipeline).

- ``differentiate``: how the measured motion is differentiated (Savitzky-Golay, Gaussian);
- ``candidates``: the candidate loads (library effects, user effects, the model's own constants);
- ``noise``: the noise floors per phase x axis block;
- ``optimize``: fitting by output error (scipy least_squares, parallel Jacobian columns);
- ``equation_error``: the whitened residual loads per phase x axis block, regressed on the candidates' columns,
  and what a term's loads add to or remove from each block;
- ``explain``: the stepwise search for an explanation (equation error shortlists, output error decides);
- ``visibility``: what the trials could have shown of each effect left out (the smallest size the search could take);
- ``verdict``: the finding in words and JSON.

Modules are imported where used (``from rotochute_sim.analysis.discovery import explain``).
"""
