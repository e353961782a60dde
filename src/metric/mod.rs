//! Distance maps and the dissimilarity ψ (placeholder).
