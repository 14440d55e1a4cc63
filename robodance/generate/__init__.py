"""The dance generator: an LSTM with a mixture-density output, trained in torch, run in onnxruntime.

``presets`` (model kinds and their hyperparameters) and ``runtime`` (the ONNX generator, no torch)
are light; ``model``, ``train``, ``export`` and ``build_model`` import torch. Import the module you
need: this package imports none of them.
"""
