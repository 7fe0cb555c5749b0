# barrier/: tree barrier with record exchange, dissemination barrier (tilewire::barrier).
tw_add_layer(barrier SOURCES src/tree_barrier.cpp src/dissemination_barrier.cpp src/exchange_model.cpp src/exchange.cpp PUBLIC_DEPS tilewire::channel)
