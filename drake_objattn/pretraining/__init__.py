"""Pretraining the perception nets on data sets rendered through the Drake
diagram: random tabletop scenes for the meta-attention's region proposals
(scene_renderer, pretrain_proposals, eval_proposals) and mug frames for the
raw-pixel baseline (mug_renderer, pretrain_raw_pixels)."""
