"""Language front end: point-cloud encoder + adaptor + causal LM emitting hand-aware bin tokens.

Modules, one concept each:

* `constants`: special-token strings shared with the dataset code (no torch).
* `tokenizer`: grasps <-> per-hand bins (`GraspCodec`), the text tokenizer and its special tokens,
  conversations -> ids/labels, constrained decoding of a grasp answer.
* `pointcloud`: object point clouds (from meshes or files), validated, in the object frame.
* `instruction`: what an instruction asks for (hand, part, per-finger contacts).
* `model`: `GraspLLM` (point encoder, adaptor, Hugging Face causal LM), checkpoints, tiny LM.
* `data`: dataset conversations -> training examples and batches.
* `bundle`: a trained model, tokenizer and codec in one folder.
* `train`: `python -m llm_frontend.train` (two stages, resumable).
* `generate`: `python -m llm_frontend.generate --refine` (proposals, Drake refinement, lift test).
* `retrieval`: the retrieval baseline (nearest training object by a point-cloud descriptor, its
  annotation-matched grasp aligned to the query; no torch).
"""
