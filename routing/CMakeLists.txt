# routing/: the layout, the router, the routing record and the packet header
# (tilewire::routing). Pure functions of the exchanged records: no transport.
tw_add_layer(routing
  SOURCES src/layout.cpp src/router.cpp src/candidate_search.cpp src/candidate_search_avx2.cpp
    src/routing_record.cpp
  PUBLIC_DEPS tilewire::core tilewire::compositor)
