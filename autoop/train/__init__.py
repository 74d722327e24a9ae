"""Training of the command model (docs/model.md): windows, the training loop, its config and saved state.

Modules: :mod:`autoop.train.windows` (samples, split, class weights, fingerprint), :mod:`autoop.train.config`
(:class:`TrainConfig`), :mod:`autoop.train.trainer` (:func:`train`), :mod:`autoop.train.state` (resumable
state), :mod:`autoop.train.history` (losses and their picture). Nothing is imported here, so that the CLI
loads torch only when it trains.
"""
