"""What every pipeline shares and imports neither pipeline: detection data, box matching,
selective-search proposals, evaluation and its figures, the checkpoint format, the
`Detector`, foreign datasets (`photos`), pretrained weights and resumable run folders."""
