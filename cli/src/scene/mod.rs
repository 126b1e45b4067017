//! Procedural triangle scenes modelled on the paper's test set, written as OBJ + MTL.
