"""Moving-least-squares machinery: neighbourhoods, weights, shape functions, embedding."""
