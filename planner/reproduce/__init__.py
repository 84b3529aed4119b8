"""The paper's worked examples and figures, as functions the CLI and the tests call."""
