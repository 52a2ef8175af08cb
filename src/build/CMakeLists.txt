# lapsph_build: a checked scene description to the engine's Model and the run's configuration.
add_library(lapsph_build STATIC build_contact.cpp build_model.cpp elastic_precompute.cpp instrument.cpp sampling.cpp task.cpp)
target_link_libraries(lapsph_build PUBLIC lapsph_organ lapsph_engine)
