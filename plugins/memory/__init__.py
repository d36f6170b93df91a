"""Memory of experiences: embedders and the Qdrant retriever."""
