// Owns the precompiled torch header shared by apps and tests.
