"""Learning the latent state: the networks (:mod:`.networks`), one loss function per equation
of the paper (:mod:`.losses`, eq. 1-6 and §3.4), the joint training loop and its cached
checkpoints (:mod:`.training`), δ and the one-step inverse model refitted on a frozen φ
(:mod:`.refine`), ψ refitted with other objectives (:mod:`.map_fit`), and the representations
compared in notebook 07 (:mod:`.registry`, :mod:`.objectives`)."""
