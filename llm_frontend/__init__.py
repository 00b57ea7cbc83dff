"""Language front end (point-cloud encoder, adaptor, causal LM emitting hand-aware bin tokens).

Placeholder package: its own issue builds the tokenizer, model, training and generation modules.
"""
